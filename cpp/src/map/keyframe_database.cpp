#include "semnav/map/keyframe_database.hpp"

#include <algorithm>
#include <map>

namespace semnav {

void KeyFrameDatabase::add(const std::shared_ptr<KeyFrame>& keyframe) {
    if (!keyframe || keyframe->bow().empty()) return;
    std::lock_guard<std::mutex> lock(mutex_);
    if (!keyframes_.emplace(keyframe.get(), keyframe).second) return;
    for (const auto& [word, weight] : keyframe->bow()) index_[word].push_back(keyframe.get());
}

void KeyFrameDatabase::erase(const KeyFrame* keyframe) {
    std::lock_guard<std::mutex> lock(mutex_);
    if (keyframes_.erase(keyframe) == 0) return;
    for (const auto& [word, weight] : keyframe->bow()) {
        auto it = index_.find(word);
        if (it == index_.end()) continue;
        auto& list = it->second;
        list.erase(std::remove(list.begin(), list.end(), keyframe), list.end());
        if (list.empty()) index_.erase(it);
    }
}

size_t KeyFrameDatabase::size() const {
    std::lock_guard<std::mutex> lock(mutex_);
    return keyframes_.size();
}

std::vector<KeyFrameDatabase::Candidate> KeyFrameDatabase::query(
    const BowVector& bow, const std::function<bool(const KeyFrame&)>& accept, double min_score,
    size_t max_candidates) const {
    // Counted by address (a pointer that may dangle is never dereferenced), then the live
    // keyframes ordered by id: which group a keyframe's score counts in (and so the
    // candidates and their order) must not depend on where the heap put it.
    std::map<KeyFrame*, int, KeyFrameIdLess> shared_words;
    std::map<KeyFrame*, std::shared_ptr<KeyFrame>, KeyFrameIdLess> alive;
    {
        std::lock_guard<std::mutex> lock(mutex_);
        std::unordered_map<const KeyFrame*, int> counts;
        for (const auto& [word, weight] : bow) {
            const auto it = index_.find(word);
            if (it == index_.end()) continue;
            for (KeyFrame* kf : it->second) ++counts[kf];
        }
        for (const auto& [address, n] : counts) {
            std::shared_ptr<KeyFrame> kf = keyframes_.at(address).lock();
            if (!kf || kf->is_bad() || !accept(*kf)) continue;
            shared_words.emplace(kf.get(), n);
            alive.emplace(kf.get(), std::move(kf));
        }
    }
    if (shared_words.empty()) return {};
    int most = 0;
    for (const auto& [kf, n] : shared_words) most = std::max(most, n);
    const int min_shared = static_cast<int>(0.8 * most);
    std::map<KeyFrame*, double, KeyFrameIdLess> scores;
    for (const auto& [kf, n] : shared_words) {
        if (n < min_shared) continue;
        const double s = bow_score(bow, kf->bow());
        if (s >= min_score) scores.emplace(kf, s);
    }
    // A true place is seen by several neighbouring keyframes: score the group.
    std::vector<Candidate> groups;
    double best_group = 0;
    for (const auto& [kf, score] : scores) {
        double group = score, best = score;
        KeyFrame* best_kf = kf;
        for (KeyFrame* neighbour : kf->best_covisible(10)) {
            const auto it = scores.find(neighbour);
            if (it == scores.end()) continue;
            group += it->second;
            if (it->second > best) {
                best = it->second;
                best_kf = neighbour;
            }
        }
        groups.push_back({alive.at(best_kf), best, group});
        best_group = std::max(best_group, group);
    }
    std::vector<Candidate> out;
    for (const Candidate& c : groups) {
        if (c.group_score < 0.75 * best_group) continue;
        const auto same = std::find_if(out.begin(), out.end(), [&](const Candidate& o) { return o.keyframe == c.keyframe; });
        if (same == out.end()) out.push_back(c);
        else if (c.group_score > same->group_score) *same = c;  // a keyframe counts with its best group
    }
    std::sort(out.begin(), out.end(), [](const Candidate& a, const Candidate& b) {
        if (a.group_score != b.group_score) return a.group_score > b.group_score;
        return a.keyframe->id() < b.keyframe->id();
    });
    if (out.size() > max_candidates) out.resize(max_candidates);
    return out;
}

}  // namespace semnav
