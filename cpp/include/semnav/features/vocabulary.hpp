#pragma once
#include <cstdint>
#include <map>
#include <string>
#include <utility>
#include <vector>

#include <opencv2/core.hpp>

namespace semnav {

/// Sparse bag-of-words vector: (word id, weight) sorted by word id, L1-normalised.
using BowVector = std::vector<std::pair<uint32_t, float>>;
/// Direct index: for a node some levels above the leaves, the features under it. Matching
/// only within a node compares a small fraction of the pairs (ORB-SLAM's SearchByBoW).
using FeatureVector = std::map<uint32_t, std::vector<int>>;

/// Levels above the leaves of the direct index that guided matching uses (ORB-SLAM: 4 of 6).
constexpr int kBowLevelsUp = 3;

/// L1 similarity of two normalised BoW vectors, in [0, 1]: 1 - |a - b|_1 / 2
/// (Galvez-Lopez and Tardos 2012, eq. 2).
double bow_score(const BowVector& a, const BowVector& b);

/// A hierarchical vocabulary of binary words (DBoW2's design): a tree with `branching`
/// children per node and `depth` levels, built by k-majority clustering of ORB descriptors;
/// leaves are words weighted by inverse document frequency.
class Vocabulary {
public:
    struct TrainOptions {
        int branching = 10;
        int depth = 5;
        int iterations = 10;  ///< k-majority rounds per node
        uint32_t seed = 1;
    };

    Vocabulary() = default;

    /// Trains on the descriptors of several images (`images[i]`: N x 32 CV_8U). The idf of
    /// a word is log(images / images containing it).
    static Vocabulary train(const std::vector<cv::Mat>& images, const TrainOptions& options);

    /// Reads the binary format written by save. Throws InputError naming the file and the
    /// problem (missing, not a vocabulary, other version, truncated, checksum).
    static Vocabulary load(const std::string& path);
    /// Writes atomically (temporary file, fsync, rename).
    void save(const std::string& path) const;

    /// Word of one 32-byte descriptor.
    uint32_t word(const uint8_t* descriptor) const;
    /// BoW vector of descriptors (N x 32 CV_8U); with `features`, also the direct index at
    /// `levels_up` levels above the leaves.
    void transform(const cv::Mat& descriptors, BowVector& bow, FeatureVector* features = nullptr,
                   int levels_up = 3) const;

    bool empty() const { return nodes_.empty(); }
    size_t num_words() const { return words_.size(); }
    int branching() const { return branching_; }
    int depth() const { return depth_; }
    /// Checksum of the content: a map records it so it is never matched with another vocabulary.
    uint64_t fingerprint() const { return fingerprint_; }
    double idf(uint32_t word) const { return nodes_[words_[word]].weight; }

    static constexpr uint32_t kFormatVersion = 1;

private:
    struct Node {
        uint8_t descriptor[32];
        uint32_t first_child = 0;  ///< children are stored contiguously
        uint16_t num_children = 0;
        uint8_t level = 0;         ///< root 0
        int32_t word = -1;         ///< leaf: word id
        uint32_t parent = 0;
        float weight = 0;          ///< leaf: idf
    };
    void index_words();
    std::string payload() const;  ///< the nodes as saved
    uint32_t leaf(const uint8_t* descriptor, int stop_level, uint32_t* node_at_level) const;

    int branching_ = 0, depth_ = 0;
    std::vector<Node> nodes_;
    std::vector<uint32_t> words_;  ///< word id -> node
    uint64_t fingerprint_ = 0;
};

}  // namespace semnav
