#pragma once
#include <cstdint>
#include <map>
#include <optional>
#include <string>
#include <unordered_map>
#include <vector>

#include "semnav/semantics/floor_plane.hpp"

namespace semnav {

/// What a place is for someone walking, from geometry alone (no training data).
enum class NavClass : uint8_t {
    Unknown = 0,
    Floor,     ///< walkable, at floor level
    Wall,      ///< a vertical surface spanning most of the body's height
    Obstacle,  ///< above the floor, below head height: in the way
    Overhang,  ///< at head height with free space under it: what a white cane misses
    DropOff,   ///< below the floor level: a step down, a hole, a platform edge
    StepUp,    ///< a low rise a foot meets: a kerb, a step
    Above,     ///< higher than the body: not in the way
};
const char* to_string(NavClass c);

struct NavigationConfig {
    double voxel = 0.05;            ///< metres
    double floor_tolerance = 0.05;  ///< |height| up to this is floor
    double drop = 0.1;              ///< lower than this below the floor is a drop-off
    double step_max = 0.25;         ///< a column whose top is at most this high is a step up
    double body_height = 2.0;       ///< the walking space ends here
    double overhang_min = 1.2;      ///< head-height band starts here
    double wall_extent = 1.2;       ///< a column occupied over this much height is a wall
    double table_min = 0.6, table_max = 1.1;  ///< table, counter, desk
    double seat_min = 0.35, seat_max = 0.55;  ///< chair, bench, sofa
    double min_surface_area = 0.06;   ///< m^2 for a table or seat surface
    double door_min = 0.65, door_max = 1.3;  ///< width of an opening in a wall that is a doorway
    double min_obstacle_area = 0.02;  ///< m^2 footprint of any other object (8 columns): smaller is depth noise
    double riser_min = 0.1, riser_max = 0.25;  ///< height between two treads of a staircase
    double tread_min = 0.15, tread_max = 0.6;  ///< depth of a tread between two risers
    int stair_min_risers = 3;         ///< fewer risers in a row are steps, not stairs
    double stair_gap = 0.25;          ///< unseen width between two treads that still touch
    int min_hits = 2;                 ///< depth points in a voxel for it to count

    void validate() const;
};

struct NavVoxel {
    Vec3 centre_w;
    double height;  ///< above the floor
    NavClass cls;
};

/// A thing a blind person asks for or must avoid, from the geometry.
struct NavObject {
    int id;
    /// "table-height surface", "seat", "obstacle", "low ceiling", "steps down", "step up",
    /// "doorway", "stairs up", "stairs down"
    std::string kind;
    Vec3 centroid_w;    ///< for surfaces: the middle of the top surface
    Vec3 extent;        ///< length, width (along axis_w and up x axis_w), height range
    Vec3 axis_w;        ///< the footprint's long axis, in the floor plane
    double top;         ///< height of the highest point above the floor
    double bottom;      ///< height of the lowest point above the floor
    int cells;          ///< footprint in voxel columns
    int steps = 0;      ///< stairs: risers from the wearer's floor level; 0 otherwise
};

/// Depth points in a voxel grid aligned with the floor: each column's occupied heights say
/// floor, wall, obstacle, overhang, drop-off or step; connected columns of one kind make
/// objects (table-height and seat-height surfaces, obstacles, low ceilings, drop-offs).
/// One thread at a time: queries share a cache of the columns.
class NavigationMap {
public:
    NavigationMap(const Plane& floor, const NavigationConfig& config);

    void integrate(const std::vector<Vec3>& points_w);
    /// Takes back points integrated before (the same coordinates): a keyframe that bundle
    /// adjustment or a loop closure moved is removed at its old pose and integrated at the new.
    void remove(const std::vector<Vec3>& points_w);
    size_t occupied() const { return hits_.size(); }
    std::vector<NavVoxel> voxels() const;
    std::vector<NavObject> objects() const;
    /// The class of the voxel each point falls in (Unknown where nothing was integrated).
    std::vector<NavClass> classify_points(const std::vector<Vec3>& points_w) const;
    const Plane& floor() const { return floor_; }
    /// Floor-frame coordinates (x, y along the floor, height above it) of a world point.
    Vec3 to_floor(const Vec3& p_w) const;
    Vec3 to_world(const Vec3& p_f) const;

private:
    struct Column {
        std::vector<std::pair<int, int>> cells;  ///< (height index, hits), sorted by height
        bool wall = false;
    };
    /// Occupied columns by key (ordered: deterministic), built once after each integrate().
    const std::map<int64_t, Column>& columns() const;
    using Cell = std::pair<int, int>;
    void add_doorways(const std::vector<Cell>& wall_cells, std::vector<NavObject>& out) const;
    /// Staircases among the non-wall columns (their columns are added to `taken`).
    void add_stairs(std::vector<NavObject>& out, std::map<Cell, bool>& taken) const;
    /// Footprint, heights and axis of a set of columns as an object of `kind`.
    NavObject make_object(const std::string& kind, const std::vector<Cell>& members, double top, double bottom,
                          double centre_height) const;
    int64_t voxel_key(const Vec3& p_w) const;
    NavClass classify(const Column& column, int iz, bool wall) const;
    bool is_wall(const Column& column) const;

    Plane floor_;
    NavigationConfig config_;
    Vec3 ex_, ey_;
    std::unordered_map<int64_t, int> hits_;
    mutable std::optional<std::map<int64_t, Column>> columns_;  // cache; not thread-safe
};

}  // namespace semnav
