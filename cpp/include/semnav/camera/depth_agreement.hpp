#pragma once
#include <opencv2/core.hpp>
#include <vector>

#include "semnav/camera/pinhole_camera.hpp"
#include "semnav/core/se3.hpp"

namespace semnav {

/// How measured depth agrees with known 3D points seen from a pose: a check of a pose found by
/// appearance alone (relocalisation, a recognised place) against the depth camera. Repeated
/// texture can match a wrong place; its geometry rarely matches too. A point the depth "sees
/// through" (the reading lies beyond it: free space where the map has a surface)
/// contradicts the pose; a nearer reading is an occlusion and says nothing.
struct DepthAgreement {
    int confirmed = 0;     ///< a reading within the tolerance of the point's depth
    int seen_through = 0;  ///< the reading lies beyond it
    int occluded = 0;      ///< something nearer is in front of it
    int decided() const { return confirmed + seen_through; }
    DepthAgreement& operator+=(const DepthAgreement& other) {
        confirmed += other.confirmed;
        seen_through += other.seen_through;
        occluded += other.occluded;
        return *this;
    }
    /// The share of the decided points the depth contradicts (0 when none is decided).
    double contradiction() const { return decided() > 0 ? double(seen_through) / decided() : 0.0; }
    /// Right relocalisations and merges measured 0.2-10 % (redkitchen, cabinet), poses at a
    /// wrong place with the same texture 27-51 % (a rendered room; benchmarks/place_checks.py),
    /// merges checked from the match's side 0.2-7 % right, 37-40 % wrong;
    /// fewer than 20 decided points (a map barely in view) say nothing either way.
    bool refutes() const { return decided() >= 20 && contradiction() > 0.25; }
};

/// Depth tolerance at depth z (m): Kinect-type noise, misregistration and map error grow with
/// distance.
inline double agreement_tolerance(double z) { return 0.05 + 0.03 * z; }
/// Points nearer than this are not checked: depth cameras read nothing or the surface behind
/// there, which would "see through" them.
constexpr double kAgreementMinDepth = 0.3;

/// A depth image kept small: the nearest and farthest reading of each `factor` x `factor`
/// block, with the camera scaled to the blocks. Enough to check a pose against, for what keeps
/// no full depth image (a keyframe: 2 x 80x60 floats, 38 kB, at VGA).
struct CoarseDepth {
    cv::Mat nearest_m, farthest_m;  ///< float metres, 0 = no reading in the block
    PinholeCamera camera;
    static CoarseDepth sample(const cv::Mat& depth_m, const PinholeCamera& camera, int factor = 8);
    bool empty() const { return nearest_m.empty(); }
};

/// Projects each of `points_w` through `T_c_w` into `depth` and compares it with the readings
/// of the block it lands in: confirmed where the block's readings reach the point's depth
/// (within the tolerance), seen through where all of them lie beyond it, else occluded. A
/// block spans both sides of a depth edge, so a point on an edge (where ORB corners are, and
/// where depth and colour misregistered by a pixel or two disagree) is not seen through.
/// Points outside the image or outside [min_depth, max_depth], and points in a block without
/// a reading, are skipped.
DepthAgreement depth_agreement(const CoarseDepth& depth, const SE3& T_c_w, const std::vector<Vec3>& points_w,
                               double min_depth, double max_depth);

}  // namespace semnav
