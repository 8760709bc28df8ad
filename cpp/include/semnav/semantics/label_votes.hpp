#pragma once
#include <cstdint>
#include <utility>
#include <vector>

namespace semnav {

/// Class id of "no class": outside the segmented crop, or not believed in this scene.
constexpr uint8_t kUnclassified = 255;

/// When a landmark's votes make a label (Sensors 2021, 21, 1536, Sec. 2.4: "the largest
/// category with a number of occurrences above a certain threshold other than uncategorized").
struct LabelFusionConfig {
    double min_votes = 3;        ///< the winning class needs at least this much vote weight
    double min_ratio = 0.5;      ///< ... and this share of all the point's votes
    double min_confidence = 0.5; ///< pixels the network is less sure of cast no vote
    bool confidence_weighted = false;  ///< a vote weighs its confidence instead of 1

    void validate() const;
};

/// One keypoint's vote: its class and weight (kUnclassified: no vote).
struct LabelVote {
    uint8_t label = kUnclassified;
    float weight = 0;
};

/// Per-landmark class counts. Small: a point is seen as a handful of classes, so a flat
/// vector of (class, weight) beats a 255-entry histogram.
class LabelVotes {
public:
    void add(uint8_t label, float weight);
    /// Takes back a vote (the observation that cast it was removed).
    void remove(uint8_t label, float weight);
    /// Adds another point's votes (when two map points are fused into one).
    void merge(const LabelVotes& other);
    /// The label under `config`, or kUnclassified when no class has won yet.
    uint8_t label(const LabelFusionConfig& config) const;
    float total() const { return total_; }
    /// The vote weight `label` has (0 when none).
    float weight(uint8_t label) const;
    const std::vector<std::pair<uint8_t, float>>& counts() const { return counts_; }

private:
    std::vector<std::pair<uint8_t, float>> counts_;
    float total_ = 0;
};

}  // namespace semnav
