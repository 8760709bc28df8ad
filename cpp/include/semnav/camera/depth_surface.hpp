#pragma once
#include <Eigen/Core>
#include <cstdint>
#include <opencv2/core.hpp>
#include <vector>

#include "semnav/camera/pinhole_camera.hpp"

namespace semnav {

/// A depth image sampled on a grid of every `stride`-th pixel as camera-frame points with
/// surface normals: what aligning one depth frame to another needs (tracking by depth where
/// colour features fail: lights off, a blank wall). Cells without depth, or whose normal
/// cannot be estimated (a depth edge), are invalid.
struct DepthSurface {
    PinholeCamera camera;
    int stride = 4;
    int cols = 0, rows = 0;
    std::vector<Eigen::Vector3f> points;   ///< camera frame, metres; row-major grid
    std::vector<Eigen::Vector3f> normals;  ///< unit, facing the camera; zero where invalid
    size_t valid = 0;                      ///< cells with a point and a normal

    /// Samples `depth_m` (float metres, the camera's size) every `stride` pixels, keeping
    /// readings in [min_depth, max_depth]. A normal comes from the neighbouring cells (central
    /// differences) when their depths differ by less than `edge_fraction` of the depth.
    static DepthSurface build(const cv::Mat& depth_m, const PinholeCamera& camera, int stride, double min_depth,
                              double max_depth, double edge_fraction = 0.05);
    /// The surface of a grid of cell depths (metres, row-major, 0 where there is none): the
    /// second half of `build`, for a surface kept in packed form.
    static DepthSurface from_cell_depths(const std::vector<float>& depths, int cols, int rows,
                                         const PinholeCamera& camera, int stride, double edge_fraction = 0.05);

    bool is_valid(size_t cell) const { return normals[cell].squaredNorm() > 0; }
    /// The grid cell a camera-frame point projects to, or -1 when it falls outside the image
    /// (or behind the camera).
    int cell_of(const Vec3& p_c) const;
};

/// A DepthSurface kept small: its cell depths in steps of 0.1 mm, two bytes each (38 kB at VGA
/// with stride 4, against 460 kB with points and normals). A keyframe keeps one so that a
/// frame in the dark can be aligned to where colour tracking put that keyframe, instead of to
/// the frames before it (whose poses drift). Depths beyond 6.5 m are not kept.
struct PackedDepthSurface {
    static constexpr double kStep = 1e-4;  ///< metres per unit
    int stride = 0, cols = 0, rows = 0;
    std::vector<uint16_t> depths;  ///< row-major; 0: no reading

    static PackedDepthSurface pack(const DepthSurface& surface);
    /// The surface again (normals recomputed; the same as the original's to the 0.1 mm steps).
    DepthSurface unpack(const PinholeCamera& camera, double edge_fraction = 0.05) const;
    bool empty() const { return depths.empty(); }
};

}  // namespace semnav
