#include "semnav/semantics/labelled_objects.hpp"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <map>
#include <tuple>

#include "semnav/core/error.hpp"

namespace semnav {

void LabelledObjectConfig::validate() const {
    if (!(link > 0.01 && link <= 5.0)) throw InputError("objects.link must be in (0.01, 5] m");
    if (min_points < 1) throw InputError("objects.min_points must be >= 1");
}

std::vector<LabelledObject> cluster_labelled_points(const std::vector<LabelledPoint>& points,
                                                    const std::array<bool, 256>& is_object, const Vec3& up_w,
                                                    const LabelledObjectConfig& config) {
    config.validate();
    if (!(up_w.norm() > 1e-9) || !up_w.allFinite()) throw InputError("object clustering needs a non-zero up direction");
    const Vec3 up = up_w.normalized();
    using Cell = std::tuple<int, int, int, int>;  // class, x, y, z
    std::map<Cell, std::vector<size_t>> cells;    // ordered: deterministic objects
    for (size_t i = 0; i < points.size(); ++i) {
        const LabelledPoint& p = points[i];
        if (!is_object[p.label] || !p.p_w.allFinite()) continue;
        const Vec3 c = p.p_w / config.link;
        cells[{p.label, int(std::floor(c.x())), int(std::floor(c.y())), int(std::floor(c.z()))}].push_back(i);
    }
    // In-plane axes for the footprint.
    const Vec3 seed = std::abs(up.x()) < 0.9 ? Vec3::UnitX() : Vec3::UnitY();
    const Vec3 ex = (seed - up * up.dot(seed)).normalized(), ey = up.cross(ex);
    std::vector<LabelledObject> out;
    std::map<Cell, bool> seen;
    for (const auto& [cell, members] : cells) {
        if (seen[cell]) continue;
        std::vector<size_t> ids;
        std::vector<Cell> stack{cell};
        seen[cell] = true;
        while (!stack.empty()) {
            const Cell c = stack.back();
            stack.pop_back();
            const auto& here = cells.at(c);
            ids.insert(ids.end(), here.begin(), here.end());
            const auto [cls, x, y, z] = c;
            for (int dx = -1; dx <= 1; ++dx)
                for (int dy = -1; dy <= 1; ++dy)
                    for (int dz = -1; dz <= 1; ++dz) {
                        const Cell n{cls, x + dx, y + dy, z + dz};
                        if (!cells.count(n) || seen[n]) continue;
                        seen[n] = true;
                        stack.push_back(n);
                    }
        }
        if (static_cast<int>(ids.size()) < config.min_points) continue;
        Vec3 mean = Vec3::Zero();
        double share = 0;
        int observations = 0;
        for (size_t i : ids) {
            mean += points[i].p_w;
            share += points[i].share;
            observations = std::max(observations, points[i].observations);
        }
        mean /= double(ids.size());
        Eigen::Matrix2d cov = Eigen::Matrix2d::Zero();
        for (size_t i : ids) {
            const Eigen::Vector2d d(ex.dot(points[i].p_w - mean), ey.dot(points[i].p_w - mean));
            cov += d * d.transpose();
        }
        const Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> pca(cov);
        const Eigen::Vector2d major = pca.eigenvectors().col(1), minor(-major.y(), major.x());
        const Vec3 axis = major.x() * ex + major.y() * ey, across = minor.x() * ex + minor.y() * ey;
        double lo[3] = {1e9, 1e9, 1e9}, hi[3] = {-1e9, -1e9, -1e9};
        for (size_t i : ids) {
            const Vec3 d = points[i].p_w - mean;
            const double t[3] = {axis.dot(d), across.dot(d), up.dot(d)};
            for (int k = 0; k < 3; ++k) lo[k] = std::min(lo[k], t[k]), hi[k] = std::max(hi[k], t[k]);
        }
        LabelledObject o;
        o.label = std::get<0>(cell);
        // The middle of its box, not the mean: a pole seen mostly at eye level is still a pole
        // from the ground up.
        o.centroid_w = mean + axis * (lo[0] + hi[0]) / 2 + across * (lo[1] + hi[1]) / 2 + up * (lo[2] + hi[2]) / 2;
        o.extent = Vec3(hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2]);
        o.axis_w = axis;
        o.points = static_cast<int>(ids.size());
        o.observations = observations;
        o.confidence = share / double(ids.size());
        out.push_back(o);
    }
    return out;
}

}  // namespace semnav
