#include "semnav/semantics/navigation_map.hpp"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <functional>
#include <climits>
#include <map>

#include "semnav/core/error.hpp"

namespace semnav {
namespace {

constexpr int64_t kBits = 21;
constexpr int64_t kOffset = int64_t(1) << (kBits - 1);
constexpr int64_t kMask = (int64_t(1) << kBits) - 1;

int64_t pack(int64_t x, int64_t y, int64_t z) {
    return ((x + kOffset) & kMask) << (2 * kBits) | ((y + kOffset) & kMask) << kBits | ((z + kOffset) & kMask);
}
void unpack(int64_t key, int& x, int& y, int& z) {
    x = static_cast<int>(((key >> (2 * kBits)) & kMask) - kOffset);
    y = static_cast<int>(((key >> kBits) & kMask) - kOffset);
    z = static_cast<int>((key & kMask) - kOffset);
}
int64_t pack_column(int x, int y) { return pack(x, y, 0); }

}  // namespace

const char* to_string(NavClass c) {
    switch (c) {
        case NavClass::Floor: return "floor";
        case NavClass::Wall: return "wall";
        case NavClass::Obstacle: return "obstacle";
        case NavClass::Overhang: return "overhang";
        case NavClass::DropOff: return "drop-off";
        case NavClass::StepUp: return "step up";
        case NavClass::Above: return "above";
        default: return "unknown";
    }
}

void NavigationConfig::validate() const {
    if (!(voxel >= 0.005 && voxel <= 1.0)) throw InputError("navigation.voxel must be in [0.005, 1] m");
    if (!(floor_tolerance > 0 && floor_tolerance < drop + floor_tolerance && step_max > floor_tolerance &&
          overhang_min > step_max && body_height > overhang_min))
        throw InputError("navigation heights must satisfy 0 < floor_tolerance < step_max < overhang_min < body_height");
    if (!(table_min < table_max && seat_min < seat_max)) throw InputError("navigation surface ranges must be ordered");
    if (min_hits < 1) throw InputError("navigation.min_hits must be >= 1");
    // A riser must rise out of the floor band (or a chain could be all floor), and three
    // risers are the fewest whose middle treads give the flight's direction.
    if (!(riser_min > floor_tolerance && riser_min < riser_max && tread_min > 0 && tread_min < tread_max &&
          stair_min_risers >= 3))
        throw InputError("navigation stairs need floor_tolerance < riser_min < riser_max, tread_min < tread_max "
                         "and at least 3 risers");
}

NavigationMap::NavigationMap(const Plane& floor, const NavigationConfig& config) : floor_(floor), config_(config) {
    config_.validate();
    const Vec3 n = floor_.normal.normalized();
    floor_.normal = n;
    // Any in-plane axes: the world x axis projected, or y when x is near the normal.
    Vec3 seed = std::abs(n.x()) < 0.9 ? Vec3::UnitX() : Vec3::UnitY();
    ex_ = (seed - n * n.dot(seed)).normalized();
    ey_ = n.cross(ex_);
}

Vec3 NavigationMap::to_floor(const Vec3& p) const { return {ex_.dot(p), ey_.dot(p), floor_.height(p)}; }

Vec3 NavigationMap::to_world(const Vec3& f) const {
    const Vec3 origin = -floor_.d * floor_.normal;  // the point of the plane nearest the world origin
    return origin + f.x() * ex_ + f.y() * ey_ + f.z() * floor_.normal;
}

int64_t NavigationMap::voxel_key(const Vec3& p) const {
    const double v = config_.voxel;
    if (!p.allFinite()) return -1;
    const Vec3 f = to_floor(p);
    const double limit = v * double(kOffset - 1);
    if (std::abs(f.x()) >= limit || std::abs(f.y()) >= limit || std::abs(f.z()) >= limit) return -1;
    // Heights are binned with the floor in the middle of bin 0, so floor noise stays in it.
    return pack(int64_t(std::floor(f.x() / v)), int64_t(std::floor(f.y() / v)), int64_t(std::floor(f.z() / v + 0.5)));
}

void NavigationMap::integrate(const std::vector<Vec3>& points_w) {
    for (const Vec3& p : points_w) {
        const int64_t key = voxel_key(p);
        if (key >= 0) ++hits_[key];
    }
    columns_.reset();
}

void NavigationMap::remove(const std::vector<Vec3>& points_w) {
    for (const Vec3& p : points_w) {
        const int64_t key = voxel_key(p);
        if (key < 0) continue;
        const auto it = hits_.find(key);
        if (it == hits_.end()) continue;  // never integrated: nothing to take back
        if (--it->second <= 0) hits_.erase(it);
    }
    columns_.reset();
}

std::vector<NavClass> NavigationMap::classify_points(const std::vector<Vec3>& points_w) const {
    const auto& cols = columns();
    std::vector<NavClass> out(points_w.size(), NavClass::Unknown);
    for (size_t i = 0; i < points_w.size(); ++i) {
        const int64_t key = voxel_key(points_w[i]);
        if (key < 0) continue;
        int x, y, z;
        unpack(key, x, y, z);
        const auto col = cols.find(pack_column(x, y));
        if (col == cols.end()) continue;
        bool present = false;
        for (const auto& [iz, hits] : col->second.cells) present |= iz == z;
        if (!present) continue;
        out[i] = classify(col->second, z, col->second.wall);
    }
    return out;
}

const std::map<int64_t, NavigationMap::Column>& NavigationMap::columns() const {
    if (columns_) return *columns_;
    std::map<int64_t, Column> out;
    for (const auto& [key, hits] : hits_) {
        if (hits < config_.min_hits) continue;
        int x, y, z;
        unpack(key, x, y, z);
        out[pack_column(x, y)].cells.emplace_back(z, hits);
    }
    for (auto& [key, column] : out) {
        std::sort(column.cells.begin(), column.cells.end());
        column.wall = is_wall(column);
    }
    columns_ = std::move(out);
    return *columns_;
}

bool NavigationMap::is_wall(const Column& column) const {
    // A vertical surface: occupied over a tall span within the body's height (gaps of one
    // voxel allowed, depth misses some).
    const double v = config_.voxel;
    int run_start = 0, previous = 0;
    bool open = false;
    for (const auto& [iz, hits] : column.cells) {
        const double h = iz * v;
        if (h <= config_.floor_tolerance || h > config_.body_height) continue;
        if (!open || iz > previous + 2) run_start = iz, open = true;
        previous = iz;
        if ((previous - run_start + 1) * v >= config_.wall_extent) return true;
    }
    return false;
}

NavClass NavigationMap::classify(const Column& column, int iz, bool wall) const {
    const double v = config_.voxel, h = iz * v;
    if (h < -config_.drop) return NavClass::DropOff;
    if (std::abs(h) <= config_.floor_tolerance) return wall ? NavClass::Wall : NavClass::Floor;
    if (h < 0) return NavClass::Floor;  // between the floor and a drop: floor noise
    if (wall) return NavClass::Wall;  // a wall is a wall above head height too
    if (h > config_.body_height) return NavClass::Above;
    double top = 0;
    bool below_head = false;  // anything between the floor and the head-height band
    for (const auto& [z, hits] : column.cells) {
        const double hz = z * v;
        if (hz > config_.body_height) continue;
        top = std::max(top, hz);
        if (hz > config_.floor_tolerance && hz < config_.overhang_min) below_head = true;
    }
    if (h >= config_.overhang_min && !below_head) return NavClass::Overhang;
    if (top <= config_.step_max) return NavClass::StepUp;
    return NavClass::Obstacle;
}

std::vector<NavVoxel> NavigationMap::voxels() const {
    std::vector<NavVoxel> out;
    const double v = config_.voxel;
    for (const auto& [key, column] : columns()) {
        int x, y, z0;
        unpack(key, x, y, z0);
        for (const auto& [iz, hits] : column.cells) {
            const Vec3 f((x + 0.5) * v, (y + 0.5) * v, iz * v);
            out.push_back({to_world(f), f.z(), classify(column, iz, column.wall)});
        }
    }
    return out;
}

std::vector<NavObject> NavigationMap::objects() const {
    const double v = config_.voxel;
    std::vector<NavObject> out;
    std::map<Cell, bool> taken;  // columns that are part of a staircase
    add_stairs(out, taken);
    // Each column gets one kind (or none), from its voxels' classes and its top surface.
    struct ColumnKind {
        std::string kind;
        double top = 0, bottom = 0;
    };
    std::map<Cell, ColumnKind> kinds;
    std::vector<Cell> wall_cells;
    for (const auto& [key, column] : columns()) {
        int x, y, z0;
        unpack(key, x, y, z0);
        const bool wall = column.wall;
        if (wall) {
            wall_cells.emplace_back(x, y);
            continue;
        }
        if (taken.count({x, y})) continue;
        bool overhang = false, drop = false, obstacle = false, step = false;
        double top = -1e9, bottom = 1e9, lowest = 1e9;
        for (const auto& [iz, hits] : column.cells) {
            const NavClass c = classify(column, iz, wall);
            const double h = iz * v;
            lowest = std::min(lowest, h);
            if (c == NavClass::Overhang) overhang = true;
            if (c == NavClass::Obstacle) obstacle = true;
            if (c == NavClass::StepUp) step = true;
            if (c == NavClass::DropOff) drop = true;
            if (c == NavClass::Obstacle || c == NavClass::Overhang || c == NavClass::StepUp) {
                top = std::max(top, h);
                bottom = std::min(bottom, h);
            }
        }
        ColumnKind k;
        if (obstacle && top >= config_.table_min && top <= config_.table_max) k.kind = "table-height surface";
        else if (obstacle && top >= config_.seat_min && top <= config_.seat_max) k.kind = "seat";
        else if (obstacle) k.kind = "obstacle";
        else if (overhang) k.kind = "low ceiling";
        else if (step) k.kind = "step up";
        else if (drop && lowest < -config_.drop) k.kind = "steps down", top = bottom = lowest;
        else continue;
        k.top = top, k.bottom = bottom;
        kinds[{x, y}] = k;
    }
    // Connected columns of the same kind (8-neighbours) are one object.
    std::map<Cell, bool> seen;
    for (const auto& [cell, kind] : kinds) {
        if (seen[cell]) continue;
        std::vector<Cell> members, stack{cell};
        seen[cell] = true;
        while (!stack.empty()) {
            const auto c = stack.back();
            stack.pop_back();
            members.push_back(c);
            for (int dx = -1; dx <= 1; ++dx)
                for (int dy = -1; dy <= 1; ++dy) {
                    const Cell n{c.first + dx, c.second + dy};
                    const auto it = kinds.find(n);
                    if (it == kinds.end() || seen[n] || it->second.kind != kind.kind) continue;
                    seen[n] = true;
                    stack.push_back(n);
                }
        }
        const double area = members.size() * v * v;
        const bool surface = kind.kind == "table-height surface" || kind.kind == "seat";
        if (area < (surface ? config_.min_surface_area : config_.min_obstacle_area)) continue;
        double top = -1e9, bottom = 1e9, top_sum = 0;
        for (const auto& m : members) {
            const ColumnKind& k = kinds.at(m);
            top = std::max(top, k.top), bottom = std::min(bottom, k.bottom), top_sum += k.top;
        }
        const double mean_top = top_sum / double(members.size());
        out.push_back(make_object(kind.kind, members, top, bottom, surface ? mean_top : (top + bottom) / 2));
    }
    add_doorways(wall_cells, out);
    for (size_t i = 0; i < out.size(); ++i) out[i].id = static_cast<int>(i);
    return out;
}

NavObject NavigationMap::make_object(const std::string& kind, const std::vector<Cell>& members, double top,
                                     double bottom, double centre_height) const {
    const double v = config_.voxel;
    auto centre_of = [v](const Cell& m) { return Eigen::Vector2d((m.first + 0.5) * v, (m.second + 0.5) * v); };
    Eigen::Vector2d mean = Eigen::Vector2d::Zero();
    for (const auto& m : members) mean += centre_of(m);
    mean /= double(members.size());
    Eigen::Matrix2d cov = Eigen::Matrix2d::Zero();
    for (const auto& m : members) cov += (centre_of(m) - mean) * (centre_of(m) - mean).transpose();
    const Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> pca(cov);
    const Eigen::Vector2d major = pca.eigenvectors().col(1), minor(-major.y(), major.x());
    double a0 = 1e9, a1 = -1e9, b0 = 1e9, b1 = -1e9;
    for (const auto& m : members) {
        const Eigen::Vector2d d = centre_of(m) - mean;
        a0 = std::min(a0, d.dot(major)), a1 = std::max(a1, d.dot(major));
        b0 = std::min(b0, d.dot(minor)), b1 = std::max(b1, d.dot(minor));
    }
    const Eigen::Vector2d centre = mean + major * (a0 + a1) / 2 + minor * (b0 + b1) / 2;
    NavObject o;
    o.id = 0;
    o.kind = kind;
    o.centroid_w = to_world(Vec3(centre.x(), centre.y(), centre_height));
    o.extent = Vec3(a1 - a0 + v, b1 - b0 + v, std::max(v, top - bottom + v));
    o.axis_w = major.x() * ex_ + major.y() * ey_;
    o.top = top, o.bottom = bottom;
    o.cells = static_cast<int>(members.size());
    return o;
}

// Stairs are treads in a row: columns are grouped into level surfaces (connected columns whose
// tops are within one voxel of the first one's: a gentle ramp breaks into pieces too deep to
// be treads), surfaces that touch (or nearly) and differ by a riser's height are linked, and the longest chain of surfaces rising (or falling) riser by
// riser, with tread-deep surfaces between its ends, is a staircase when it has enough risers.
// A single step stays a "step up" / "steps down"; without this a flight of stairs up reads as
// a step, a seat and a table.
void NavigationMap::add_stairs(std::vector<NavObject>& out, std::map<Cell, bool>& taken) const {
    const double v = config_.voxel;
    std::map<Cell, int> level;  // each non-wall column's top below head height, in voxels
    for (const auto& [key, column] : columns()) {
        if (column.wall) continue;
        int x, y, z0;
        unpack(key, x, y, z0);
        int top = INT32_MIN;
        for (const auto& [iz, hits] : column.cells)
            if (iz * v < config_.overhang_min) top = std::max(top, iz);
        if (top != INT32_MIN) level[{x, y}] = top;
    }
    struct Surface {
        std::vector<Cell> cells;
        double height = 0;
        std::map<int, bool> touches;
    };
    std::vector<Surface> surfaces;
    std::map<Cell, int> surface_of;
    for (const auto& [cell, lv] : level) {
        if (surface_of.count(cell)) continue;
        Surface s;
        const int id = static_cast<int>(surfaces.size());
        std::vector<Cell> stack{cell};
        surface_of[cell] = id;
        while (!stack.empty()) {
            const Cell c = stack.back();
            stack.pop_back();
            s.cells.push_back(c);
            s.height += level.at(c) * v;
            for (int dx = -1; dx <= 1; ++dx)
                for (int dy = -1; dy <= 1; ++dy) {
                    const Cell n{c.first + dx, c.second + dy};
                    const auto it = level.find(n);
                    if (it == level.end() || surface_of.count(n) || std::abs(it->second - lv) > 1) continue;
                    surface_of[n] = id;
                    stack.push_back(n);
                }
        }
        s.height /= double(s.cells.size());
        surfaces.push_back(std::move(s));
    }
    // Surfaces touch across a few unseen columns too: from above a flight down, each tread's
    // near part is hidden behind the nosing of the one above it.
    const int reach = std::max(1, static_cast<int>(std::round(config_.stair_gap / v)));
    for (const auto& [cell, id] : surface_of) {
        bool edge = false;
        for (int dx = -1; dx <= 1 && !edge; ++dx)
            for (int dy = -1; dy <= 1 && !edge; ++dy) {
                const auto it = surface_of.find({cell.first + dx, cell.second + dy});
                edge = it == surface_of.end() || it->second != id;
            }
        if (!edge) continue;
        for (int dx = -reach; dx <= reach; ++dx)
            for (int dy = -reach; dy <= reach; ++dy) {
                const auto it = surface_of.find({cell.first + dx, cell.second + dy});
                if (it != surface_of.end() && it->second != id) surfaces[id].touches[it->second] = true;
            }
    }
    auto centre_of = [&](const Surface& s) {
        Eigen::Vector2d m = Eigen::Vector2d::Zero();
        for (const auto& c : s.cells) m += Eigen::Vector2d((c.first + 0.5) * v, (c.second + 0.5) * v);
        return Eigen::Vector2d(m / double(s.cells.size()));
    };
    const double min_tread_area = config_.tread_min * 0.3, max_tread_area = config_.tread_max * 4.0;
    auto at_floor_level = [&](const Surface& s) { return std::abs(s.height) <= config_.floor_tolerance; };
    auto tread_sized = [&](const Surface& s) {  // 0.3 to 4 m wide
        const double area = s.cells.size() * v * v;
        return !at_floor_level(s) && area >= min_tread_area && area <= max_tread_area;
    };
    std::vector<bool> used(surfaces.size(), false);
    for (;;) {
        // Longest rising chain ending at each surface (surfaces in order of height).
        std::vector<int> order(surfaces.size());
        for (size_t i = 0; i < order.size(); ++i) order[i] = static_cast<int>(i);
        std::sort(order.begin(), order.end(), [&](int a, int b) {
            return surfaces[a].height != surfaces[b].height ? surfaces[a].height < surfaces[b].height : a < b;
        });
        std::vector<int> risers(surfaces.size(), 0), previous(surfaces.size(), -1);
        for (int r : order) {
            if (used[r]) continue;
            for (const auto& [q, yes] : surfaces[r].touches) {
                const double rise = surfaces[r].height - surfaces[q].height;
                if (used[q] || rise < config_.riser_min || rise > config_.riser_max) continue;
                // Only a tread-sized surface may be a step in the middle of a chain: not the
                // floor (a flight down and a flight up from one floor are two staircases).
                if (risers[q] > 0 && !tread_sized(surfaces[q])) continue;
                if (risers[q] + 1 > risers[r]) risers[r] = risers[q] + 1, previous[r] = q;
            }
        }
        int best = -1;
        for (int r : order)
            if (!used[r] && risers[r] >= config_.stair_min_risers && (best < 0 || risers[r] > risers[best])) best = r;
        if (best < 0) return;
        std::vector<int> chain;  // bottom to top
        for (int r = best; r >= 0; r = previous[r]) chain.insert(chain.begin(), r);
        for (int r : chain) used[r] = used[r] || !at_floor_level(surfaces[r]);  // the floor joins other flights
        // The middle surfaces must be tread-deep along the flight's direction, which is the
        // line through them (the ends may be a whole floor or landing, centred anywhere).
        const Eigen::Vector2d dir = (centre_of(surfaces[chain[chain.size() - 2]]) - centre_of(surfaces[chain[1]])).normalized();
        bool treads = dir.allFinite();
        for (size_t i = 1; treads && i + 1 < chain.size(); ++i) {
            double lo = 1e9, hi = -1e9;
            for (const auto& c : surfaces[chain[i]].cells) {
                const double t = dir.dot(Eigen::Vector2d((c.first + 0.5) * v, (c.second + 0.5) * v));
                lo = std::min(lo, t), hi = std::max(hi, t);
            }
            const double depth = hi - lo + v;
            treads = depth >= config_.tread_min && depth <= config_.tread_max;
        }
        if (!treads) continue;
        // A flight the wearer can walk starts or ends at their floor level; one with both
        // ends above it is furniture (things stacked on a counter read as three risers).
        if (!at_floor_level(surfaces[chain.front()]) && !at_floor_level(surfaces[chain.back()])) continue;
        // Which way the wearer meets it: from the end at their floor level.
        const double bottom_h = surfaces[chain.front()].height, top_h = surfaces[chain.back()].height;
        const bool down = std::abs(top_h) <= config_.floor_tolerance || (std::abs(bottom_h) > config_.floor_tolerance && top_h < 0);
        // The flight is its steps: the surfaces off the wearer's floor level that are tread-deep
        // (a landing or the lower floor beyond is not part of it).
        std::vector<Cell> members;
        double top = -1e9, bottom = 1e9, height_sum = 0;
        for (size_t i = 0; i < chain.size(); ++i) {
            const Surface& s = surfaces[chain[i]];
            if (at_floor_level(s)) continue;
            const bool end = i == 0 || i + 1 == chain.size();
            if (end) {
                double lo = 1e9, hi = -1e9;
                for (const auto& c : s.cells) {
                    const double t = dir.dot(Eigen::Vector2d((c.first + 0.5) * v, (c.second + 0.5) * v));
                    lo = std::min(lo, t), hi = std::max(hi, t);
                }
                if (hi - lo + v > config_.tread_max) continue;
            }
            for (const auto& c : s.cells) members.push_back(c), taken[c] = true;
            top = std::max(top, s.height), bottom = std::min(bottom, s.height);
            height_sum += s.height * double(s.cells.size());
        }
        if (members.empty()) continue;
        // A landing or lower floor at its end belongs to the staircase, not to another object.
        for (int r : {chain.front(), chain.back()})
            if (!at_floor_level(surfaces[r]))
                for (const auto& c : surfaces[r].cells) taken[c] = true;
        NavObject o = make_object(down ? "stairs down" : "stairs up", members, top, bottom,
                                  height_sum / double(members.size()));
        o.steps = static_cast<int>(chain.size()) - 1;
        out.push_back(o);
    }
}

// A doorway is a door-wide gap between two straight wall pieces on one line: connected wall
// columns are pieces, each with its direction (PCA) and extent along it; two pieces that are
// parallel, on the same line, and leave a gap of door_min..door_max with no wall in it make
// a doorway in the middle of the gap.
void NavigationMap::add_doorways(const std::vector<Cell>& wall_cells, std::vector<NavObject>& out) const {
    const double v = config_.voxel;
    std::map<std::pair<int, int>, int> piece_of;
    for (const auto& c : wall_cells) piece_of[c] = -1;
    struct Piece {
        Eigen::Vector2d mean, dir;
        bool straight = false;  ///< long and thin enough to give the wall's direction
        std::vector<Eigen::Vector2d> cells;
    };
    std::vector<Piece> pieces;
    for (auto& [cell, id] : piece_of) {
        if (id >= 0) continue;
        Piece piece;
        std::vector<std::pair<int, int>> stack{cell};
        id = static_cast<int>(pieces.size());
        while (!stack.empty()) {
            const auto c = stack.back();
            stack.pop_back();
            piece.cells.emplace_back((c.first + 0.5) * v, (c.second + 0.5) * v);
            for (int dx = -1; dx <= 1; ++dx)
                for (int dy = -1; dy <= 1; ++dy) {
                    const auto it = piece_of.find({c.first + dx, c.second + dy});
                    if (it == piece_of.end() || it->second >= 0) continue;
                    it->second = id;
                    stack.push_back(it->first);
                }
        }
        if (piece.cells.size() < 2) continue;  // a door jamb seen from inside is a column or two
        piece.mean = Eigen::Vector2d::Zero();
        for (const auto& p : piece.cells) piece.mean += p;
        piece.mean /= double(piece.cells.size());
        Eigen::Matrix2d cov = Eigen::Matrix2d::Zero();
        for (const auto& p : piece.cells) cov += (p - piece.mean) * (p - piece.mean).transpose();
        const Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> pca(cov);
        piece.straight = piece.cells.size() >= 6 && pca.eigenvalues()(1) > 4 * pca.eigenvalues()(0);
        piece.dir = pca.eigenvectors().col(1);
        pieces.push_back(std::move(piece));
    }
    const double max_offset = 0.2, cos_parallel = std::cos(15.0 * M_PI / 180);
    for (size_t i = 0; i < pieces.size(); ++i)
        for (size_t j = i + 1; j < pieces.size(); ++j) {
            const Piece &a = pieces[i], &b = pieces[j];
            if (!a.straight && !b.straight) continue;
            if (a.straight && b.straight && std::abs(a.dir.dot(b.dir)) < cos_parallel) continue;
            const Eigen::Vector2d dir = a.straight ? a.dir : b.dir, normal(-dir.y(), dir.x());
            if (std::abs(normal.dot(b.mean - a.mean)) > max_offset) continue;
            auto range = [&](const Piece& p) {
                double lo = 1e9, hi = -1e9;
                for (const auto& c : p.cells) lo = std::min(lo, dir.dot(c - a.mean)), hi = std::max(hi, dir.dot(c - a.mean));
                return std::make_pair(lo, hi);
            };
            auto [a0, a1] = range(a);
            auto [b0, b1] = range(b);
            if (b0 < a0) std::swap(a0, b0), std::swap(a1, b1);
            const double gap = b0 - a1 - v;  // free width between the pieces' faces
            if (gap < config_.door_min || gap > config_.door_max) continue;
            bool blocked = false;  // any other wall in the gap on this line
            for (const auto& p : pieces)
                for (const auto& c : p.cells) {
                    const double t = dir.dot(c - a.mean);
                    if (t > a1 + v && t < b0 - v && std::abs(normal.dot(c - a.mean)) < max_offset) blocked = true;
                }
            if (blocked) continue;
            const double t = (a1 + b0) / 2;
            const double offset = (normal.dot(a.mean - a.mean) + normal.dot(b.mean - a.mean)) / 2;
            const Eigen::Vector2d centre = a.mean + dir * t + normal * offset;
            NavObject o;
            o.id = static_cast<int>(out.size());
            o.kind = "doorway";
            o.centroid_w = to_world(Vec3(centre.x(), centre.y(), 1.0));
            o.extent = Vec3(gap, v, 2.0);
            o.axis_w = dir.x() * ex_ + dir.y() * ey_;
            o.top = 2.0, o.bottom = 0.0;
            o.cells = static_cast<int>(std::round(gap / v));
            out.push_back(o);
        }
}

}  // namespace semnav
