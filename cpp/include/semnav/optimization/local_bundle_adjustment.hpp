#pragma once
#include <atomic>
#include <functional>
#include <memory>

#include "semnav/camera/pinhole_camera.hpp"
#include "semnav/features/orb_config.hpp"
#include "semnav/map/keyframe_moves.hpp"
#include "semnav/map/map.hpp"

namespace semnav {

/// How a bundle adjustment factors its reduced camera matrix (the Schur complement over the
/// keyframes). Dense is quickest for a local window; its cost grows with the cube of the
/// keyframes, so a whole map is factored sparse (the covisibility graph leaves most keyframe
/// pairs unlinked). Automatic picks by the number of keyframes optimised (`solver_for`).
enum class BaLinearSolver { Automatic, DenseSchur, SparseSchur };

/// What Automatic picks for `keyframes` optimised keyframes: dense up to 150, sparse above
/// (the break-even on benchmarks/global_ba.py's walks), dense where Ceres has no sparse backend.
BaLinearSolver solver_for(size_t keyframes);

struct LocalBundleAdjustmentResult {
    int keyframes = 0, fixed_keyframes = 0, points = 0, observations = 0;
    int outliers_removed = 0;
    /// Global BA: keyframes tracking made while it solved, moved with their parents.
    int keyframes_carried = 0;
    /// Stopped by `abort`: a local BA keeps what it solved by then (first pass: its outliers
    /// judged, no second pass); see GlobalBundleAdjustmentOptions::abort for the global one.
    bool aborted = false;
    /// The solve failed (Ceres found no usable solution): nothing was written to the map.
    bool failed = false;
    BaLinearSolver solver_used = BaLinearSolver::DenseSchur;  ///< as Ceres reports it
};

/// Local bundle adjustment around `keyframe` with Ceres: the keyframe and its covisible
/// neighbours (plus up to `extra_keyframes` of their best neighbours) are optimised together
/// with every point they see; keyframes that see those
/// points but lie outside the window are held fixed (as is the first keyframe, the gauge).
/// Residuals are ORB-SLAM's RGB-D ones: (u, v) plus the virtual right coordinate where the
/// keypoint has depth, whitened by the level sigma, under a Huber kernel. A first pass of
/// 5 iterations is followed by outlier removal and a second pass of 10; outlier observations
/// are then erased from the map.
///
/// Locking: the problem is copied under a shared lock, solved with no lock held, and written
/// back under the exclusive lock. `abort` (may be null) stops the solver early, e.g. when
/// tracking has a new keyframe waiting; what it solved by then (at least one iteration) is
/// kept and written back.
LocalBundleAdjustmentResult local_bundle_adjustment(Map& map, KeyFrame& keyframe, const PinholeCamera& camera,
                                                    const ScalePyramid& pyramid,
                                                    const std::atomic<bool>* abort = nullptr,
                                                    int extra_keyframes = 0);

/// The same over every keyframe of one map of the atlas (its origin holds the gauge): run
/// after a loop correction and once the map is complete (the end of a run), `iterations` in
/// the second pass. Keyframes tracking added while it solved (the map lock is free then)
/// follow their spanning-tree parents, and their points them (`carry_unlisted_keyframes`).
struct GlobalBundleAdjustmentOptions {
    int iterations = 20;                          ///< of the second pass (after outliers are dropped)
    /// Set to stop the solve. In the first pass poses and points stay where they were; in the
    /// second, the first pass's result and the outliers it found are written.
    const std::atomic<bool>* abort = nullptr;
    /// Runs under the exclusive lock right after the poses are written, with the carried
    /// keyframes in its record (the tracker follows the keyframes it tracks against).
    std::function<void(const KeyframeMoves&)> on_moved;
    /// Forces a factorisation (benchmarks compare them); by default `solver_for` picks.
    BaLinearSolver solver = BaLinearSolver::Automatic;
};
LocalBundleAdjustmentResult global_bundle_adjustment(Map& map, uint32_t map_id, const PinholeCamera& camera,
                                                     const ScalePyramid& pyramid,
                                                     const GlobalBundleAdjustmentOptions& options = {});

}  // namespace semnav
