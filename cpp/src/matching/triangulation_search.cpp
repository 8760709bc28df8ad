#include "semnav/features/descriptor.hpp"
#include "semnav/matching/matcher.hpp"

namespace semnav {

std::vector<std::pair<int, int>> Matcher::search_for_triangulation(const KeyFrame& kf1, const KeyFrame& kf2) const {
    // Fundamental matrix F12 with x1^T F12 x2 = 0 from the two poses.
    const SE3 T_12 = kf1.T_c_w() * kf2.T_w_c();
    const Mat3 K = (Mat3() << camera_.fx, 0, camera_.cx, 0, camera_.fy, camera_.cy, 0, 0, 1).finished();
    const Mat3 F12 = K.transpose().inverse() * hat(T_12.translation()) * T_12.linear() * K.inverse();
    // The epipole of kf1 in kf2: matches next to it are ill-conditioned.
    const Vec3 c1_in_2 = kf2.T_c_w() * kf1.camera_center();
    const bool epipole_visible = c1_in_2.z() > 0;
    const Vec2 epipole = epipole_visible ? camera_.project(c1_in_2) : Vec2(-1e9, -1e9);

    const FrameFeatures& f1 = kf1.features();
    const FrameFeatures& f2 = kf2.features();
    std::vector<int> free2;
    for (size_t j = 0; j < f2.size(); ++j)
        if (!kf2.point(j) || kf2.point(j)->is_bad()) free2.push_back(static_cast<int>(j));
    std::vector<int> best_for2(f2.size(), 257), owner(f2.size(), -1);
    for (size_t i = 0; i < f1.size(); ++i) {
        if (kf1.point(i) && !kf1.point(i)->is_bad()) continue;
        const cv::KeyPoint& k1 = f1.keypoints[i];
        const Eigen::Vector3d line = F12.transpose() * Eigen::Vector3d(k1.pt.x, k1.pt.y, 1.0);  // in image 2
        const double norm2 = line.x() * line.x() + line.y() * line.y();
        if (norm2 < 1e-18) continue;
        int best = 257, second = 257, best_j = -1;
        for (int j : free2) {
            const int d = hamming_distance(f1.descriptor(i), f2.descriptor(j));
            if (d > kMatchThresholdLow || d >= second) continue;
            const cv::KeyPoint& k2 = f2.keypoints[j];
            if (epipole_visible) {
                const double ex = epipole.x() - k2.pt.x, ey = epipole.y() - k2.pt.y;
                if (ex * ex + ey * ey < 100 * pyramid_.sigma2[k2.octave]) continue;
            }
            const double dist = line.x() * k2.pt.x + line.y() * k2.pt.y + line.z();
            if (dist * dist / norm2 >= 3.84 * pyramid_.sigma2[k2.octave]) continue;
            if (d < best) {
                second = best;
                best = d;
                best_j = j;
            } else {
                second = d;
            }
        }
        if (best_j < 0 || best > 0.6 * second) continue;
        if (best < best_for2[best_j]) {
            best_for2[best_j] = best;
            owner[best_j] = static_cast<int>(i);
        }
    }
    RotationHistogram histogram;
    for (size_t j = 0; j < f2.size(); ++j)
        if (owner[j] >= 0) histogram.add(f1.keypoints[owner[j]].angle, f2.keypoints[j].angle, static_cast<int>(j));
    for (int j : histogram.rejected()) owner[j] = -1;
    std::vector<std::pair<int, int>> pairs;
    for (size_t j = 0; j < f2.size(); ++j)
        if (owner[j] >= 0) pairs.emplace_back(owner[j], static_cast<int>(j));
    return pairs;
}

}  // namespace semnav
