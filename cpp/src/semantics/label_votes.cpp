#include "semnav/semantics/label_votes.hpp"

#include <cmath>

#include "semnav/core/error.hpp"

namespace semnav {

void LabelFusionConfig::validate() const {
    if (!(min_votes > 0) || !std::isfinite(min_votes)) throw InputError("semantics.min_votes must be positive");
    if (!(min_ratio > 0 && min_ratio <= 1)) throw InputError("semantics.min_ratio must be in (0, 1]");
    if (!(min_confidence >= 0 && min_confidence < 1)) throw InputError("semantics.min_confidence must be in [0, 1)");
}

void LabelVotes::add(uint8_t label, float weight) {
    if (label == kUnclassified || !(weight > 0)) return;
    total_ += weight;
    for (auto& [cls, count] : counts_)
        if (cls == label) {
            count += weight;
            return;
        }
    counts_.emplace_back(label, weight);
}

void LabelVotes::remove(uint8_t label, float weight) {
    if (label == kUnclassified || !(weight > 0)) return;
    for (size_t i = 0; i < counts_.size(); ++i)
        if (counts_[i].first == label) {
            counts_[i].second -= weight;
            total_ -= weight;
            if (counts_[i].second <= 1e-6f) counts_.erase(counts_.begin() + long(i));
            if (counts_.empty()) total_ = 0;  // no drift from float sums
            return;
        }
}

void LabelVotes::merge(const LabelVotes& other) {
    for (const auto& [cls, count] : other.counts_) add(cls, count);
}

float LabelVotes::weight(uint8_t label) const {
    for (const auto& [cls, count] : counts_)
        if (cls == label) return count;
    return 0;
}

uint8_t LabelVotes::label(const LabelFusionConfig& config) const {
    uint8_t best = kUnclassified;
    float best_count = 0;
    for (const auto& [cls, count] : counts_)
        if (count > best_count || (count == best_count && cls < best)) best = cls, best_count = count;
    if (best_count < config.min_votes || best_count < config.min_ratio * total_) return kUnclassified;
    return best;
}

}  // namespace semnav
