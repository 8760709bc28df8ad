#include "semnav/camera/depth_surface.hpp"

#include <algorithm>
#include <cmath>

#include "semnav/core/error.hpp"

namespace semnav {

DepthSurface DepthSurface::build(const cv::Mat& depth_m, const PinholeCamera& camera, int stride, double min_depth,
                                 double max_depth, double edge_fraction) {
    if (depth_m.type() != CV_32FC1) throw InputError("depth surface: depth must be float32 metres");
    if (stride < 1) throw InputError("depth surface: stride must be >= 1");
    const int cols = (depth_m.cols + stride - 1) / stride;
    const int rows = (depth_m.rows + stride - 1) / stride;
    std::vector<float> depths(static_cast<size_t>(cols) * rows, 0.0f);
    // Each cell's depth is the mean of its block's readings that agree with the block's centre
    // (within 3 %): a Kinect-class reading is quantised and noisy by ~1 cm at 2-3 m, which
    // would make normals from neighbours a few pixels apart point anywhere.
    for (int r = 0; r < rows; ++r) {
        const int v0 = r * stride, v1 = std::min(depth_m.rows, v0 + stride);
        for (int c = 0; c < cols; ++c) {
            const int u0 = c * stride, u1 = std::min(depth_m.cols, u0 + stride);
            const float centre = depth_m.at<float>((v0 + v1 - 1) / 2, (u0 + u1 - 1) / 2);
            if (!(centre >= min_depth && centre <= max_depth)) continue;
            double sum = 0;
            int count = 0;
            for (int v = v0; v < v1; ++v) {
                const float* row = depth_m.ptr<float>(v);
                for (int u = u0; u < u1; ++u)
                    if (std::abs(row[u] - centre) <= 0.03f * centre) {
                        sum += row[u];
                        ++count;
                    }
            }
            depths[static_cast<size_t>(r) * cols + c] = static_cast<float>(sum / count);
        }
    }
    return from_cell_depths(depths, cols, rows, camera, stride, edge_fraction);
}

DepthSurface DepthSurface::from_cell_depths(const std::vector<float>& depths, int cols, int rows,
                                            const PinholeCamera& camera, int stride, double edge_fraction) {
    if (cols < 0 || rows < 0 || depths.size() != static_cast<size_t>(cols) * rows)
        throw InputError("depth surface: the cell depths do not fill the grid");
    if (stride < 1) throw InputError("depth surface: stride must be >= 1");
    DepthSurface surface;
    surface.camera = camera;
    surface.stride = stride;
    surface.cols = cols;
    surface.rows = rows;
    const size_t cells = depths.size();
    surface.points.assign(cells, Eigen::Vector3f::Zero());
    surface.normals.assign(cells, Eigen::Vector3f::Zero());
    // Grid pixel centres, undistorted once: points lie on the ideal pinhole rays.
    std::vector<Vec2> pixels;
    pixels.reserve(cells);
    const double half = (stride - 1) / 2.0;
    for (int r = 0; r < rows; ++r)
        for (int c = 0; c < cols; ++c) pixels.emplace_back(c * stride + half, r * stride + half);
    camera.undistort(pixels);
    for (size_t k = 0; k < cells; ++k)
        if (depths[k] > 0) surface.points[k] = camera.unproject(pixels[k].x(), pixels[k].y(), depths[k]).cast<float>();
    const auto at = [&surface](int r, int c) -> const Eigen::Vector3f& {
        return surface.points[static_cast<size_t>(r) * surface.cols + c];
    };
    for (int r = 1; r + 1 < surface.rows; ++r) {
        for (int c = 1; c + 1 < surface.cols; ++c) {
            const Eigen::Vector3f& p = at(r, c);
            if (p.z() <= 0) continue;
            const Eigen::Vector3f &left = at(r, c - 1), &right = at(r, c + 1), &up = at(r - 1, c), &down = at(r + 1, c);
            const float tolerance = static_cast<float>(edge_fraction) * p.z();
            bool smooth = true;
            for (const Eigen::Vector3f* q : {&left, &right, &up, &down})
                smooth = smooth && q->z() > 0 && std::abs(q->z() - p.z()) < tolerance;
            if (!smooth) continue;  // a depth edge: either side may be the other surface
            Eigen::Vector3f n = (right - left).cross(down - up);
            const float length = n.norm();
            if (!(length > 0)) continue;
            n /= length;
            if (n.dot(p) > 0) n = -n;
            surface.normals[static_cast<size_t>(r) * surface.cols + c] = n;
            ++surface.valid;
        }
    }
    return surface;
}

int DepthSurface::cell_of(const Vec3& p_c) const {
    Vec2 uv;
    if (!camera.raw_pixel(p_c, uv)) return -1;
    const int c = static_cast<int>(std::floor(uv.x() / stride));
    const int r = static_cast<int>(std::floor(uv.y() / stride));
    if (c < 0 || r < 0 || c >= cols || r >= rows) return -1;
    return r * cols + c;
}

PackedDepthSurface PackedDepthSurface::pack(const DepthSurface& surface) {
    PackedDepthSurface packed;
    packed.stride = surface.stride;
    packed.cols = surface.cols;
    packed.rows = surface.rows;
    packed.depths.resize(surface.points.size());
    for (size_t k = 0; k < surface.points.size(); ++k) {
        const double units = std::round(surface.points[k].z() / kStep);
        packed.depths[k] = units >= 1 && units <= 65535 ? static_cast<uint16_t>(units) : 0;
    }
    return packed;
}

DepthSurface PackedDepthSurface::unpack(const PinholeCamera& camera, double edge_fraction) const {
    std::vector<float> metres(depths.size());
    for (size_t k = 0; k < depths.size(); ++k) metres[k] = static_cast<float>(depths[k] * kStep);
    return DepthSurface::from_cell_depths(metres, cols, rows, camera, stride, edge_fraction);
}

}  // namespace semnav
