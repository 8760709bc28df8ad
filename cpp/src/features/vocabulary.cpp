#include "semnav/features/vocabulary.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>
#include <fstream>
#include <numeric>
#include <random>
#include <set>

#include "semnav/core/atomic_file.hpp"
#include "semnav/core/binary.hpp"
#include "semnav/core/error.hpp"
#include "semnav/features/descriptor.hpp"

namespace semnav {
namespace {

constexpr char kMagic[8] = {'S', 'N', 'V', 'O', 'C', 'A', 'B', '\0'};
constexpr size_t kHeaderBytes = 8 + 5 * 4 + 2 * 8;
constexpr size_t kNodeBytes = 32 + 4 + 2 + 1 + 1 + 4 + 4 + 4;

/// Bitwise majority of the descriptors: the binary "mean" of a cluster (k-majority).
void majority(const std::vector<const uint8_t*>& members, uint8_t* out) {
    int ones[256] = {};
    for (const uint8_t* d : members)
        for (int bit = 0; bit < 256; ++bit) ones[bit] += (d[bit >> 3] >> (7 - (bit & 7))) & 1;
    std::memset(out, 0, kDescriptorBytes);
    const int half = static_cast<int>(members.size()) / 2;
    for (int bit = 0; bit < 256; ++bit)
        if (ones[bit] > half) out[bit >> 3] |= static_cast<uint8_t>(1 << (7 - (bit & 7)));
}

}  // namespace

double bow_score(const BowVector& a, const BowVector& b) {
    double score = 0;
    auto ia = a.begin(), ib = b.begin();
    while (ia != a.end() && ib != b.end()) {
        if (ia->first < ib->first) {
            ++ia;
        } else if (ib->first < ia->first) {
            ++ib;
        } else {
            const double va = ia->second, vb = ib->second;
            score += std::abs(va) + std::abs(vb) - std::abs(va - vb);
            ++ia;
            ++ib;
        }
    }
    return 0.5 * score;
}

Vocabulary Vocabulary::train(const std::vector<cv::Mat>& images, const TrainOptions& options) {
    if (options.branching < 2 || options.branching > 64) throw InputError("vocabulary branching must be in [2, 64]");
    if (options.depth < 1 || options.depth > 8) throw InputError("vocabulary depth must be in [1, 8]");
    if (options.iterations < 1) throw InputError("vocabulary iterations must be >= 1");
    std::vector<const uint8_t*> all;
    for (const cv::Mat& image : images) {
        if (image.empty()) continue;
        if (image.type() != CV_8UC1 || image.cols != kDescriptorBytes || !image.isContinuous())
            throw InputError("vocabulary training needs N x 32 uint8 ORB descriptors per image");
        for (int r = 0; r < image.rows; ++r) all.push_back(image.ptr<uint8_t>(r));
    }
    if (all.size() < static_cast<size_t>(options.branching))
        throw InputError("vocabulary training got " + std::to_string(all.size()) + " descriptors: too few");

    Vocabulary vocabulary;
    vocabulary.branching_ = options.branching;
    vocabulary.depth_ = options.depth;
    std::vector<Node>& nodes = vocabulary.nodes_;
    nodes.emplace_back();  // root: no descriptor
    std::mt19937 rng(options.seed);

    // Depth-first so each node's children are appended contiguously.
    struct Task {
        uint32_t node;
        std::vector<const uint8_t*> members;
    };
    std::vector<Task> stack;
    stack.push_back({0, std::move(all)});
    while (!stack.empty()) {
        Task task = std::move(stack.back());
        stack.pop_back();
        const int level = nodes[task.node].level;
        if (level >= options.depth) continue;  // a leaf
        std::vector<std::vector<const uint8_t*>> clusters;
        if (task.members.size() <= static_cast<size_t>(options.branching)) {
            // Too few to cluster: each distinct descriptor is a child.
            std::set<std::vector<uint8_t>> distinct;
            for (const uint8_t* d : task.members)
                if (distinct.insert(std::vector<uint8_t>(d, d + kDescriptorBytes)).second) clusters.push_back({d});
            if (clusters.size() < 2) continue;
        } else {
            // k-means++ seeding by squared Hamming distance, then k-majority rounds.
            const size_t n = task.members.size();
            std::vector<std::array<uint8_t, 32>> centres;
            std::vector<double> nearest(n, 1e18);
            std::uniform_int_distribution<size_t> pick(0, n - 1);
            const uint8_t* first = task.members[pick(rng)];
            centres.emplace_back();
            std::memcpy(centres.back().data(), first, kDescriptorBytes);
            while (centres.size() < static_cast<size_t>(options.branching)) {
                double total = 0;
                for (size_t i = 0; i < n; ++i) {
                    const double d = hamming_distance(task.members[i], centres.back().data());
                    nearest[i] = std::min(nearest[i], d * d);
                    total += nearest[i];
                }
                if (total <= 0) break;  // all members equal some centre
                std::uniform_real_distribution<double> u(0, total);
                double target = u(rng);
                size_t chosen = n - 1;
                for (size_t i = 0; i < n; ++i) {
                    target -= nearest[i];
                    if (target <= 0) {
                        chosen = i;
                        break;
                    }
                }
                centres.emplace_back();
                std::memcpy(centres.back().data(), task.members[chosen], kDescriptorBytes);
            }
            std::vector<int> assignment(n, -1);
            for (int round = 0; round < options.iterations; ++round) {
                bool changed = false;
                for (size_t i = 0; i < n; ++i) {
                    int best = 0, best_distance = 257;
                    for (size_t c = 0; c < centres.size(); ++c) {
                        const int d = hamming_distance(task.members[i], centres[c].data());
                        if (d < best_distance) {
                            best_distance = d;
                            best = static_cast<int>(c);
                        }
                    }
                    if (assignment[i] != best) {
                        assignment[i] = best;
                        changed = true;
                    }
                }
                clusters.assign(centres.size(), {});
                for (size_t i = 0; i < n; ++i) clusters[assignment[i]].push_back(task.members[i]);
                if (!changed) break;
                for (size_t c = 0; c < centres.size(); ++c)
                    if (!clusters[c].empty()) majority(clusters[c], centres[c].data());
            }
            clusters.erase(std::remove_if(clusters.begin(), clusters.end(), [](const auto& c) { return c.empty(); }),
                           clusters.end());
            if (clusters.size() < 2) continue;
        }
        const uint32_t first_child = static_cast<uint32_t>(nodes.size());
        nodes[task.node].first_child = first_child;
        nodes[task.node].num_children = static_cast<uint16_t>(clusters.size());
        for (auto& members : clusters) {
            Node child;
            majority(members, child.descriptor);
            child.level = static_cast<uint8_t>(level + 1);
            child.parent = task.node;
            nodes.push_back(child);
        }
        for (size_t c = clusters.size(); c-- > 0;) stack.push_back({first_child + static_cast<uint32_t>(c), std::move(clusters[c])});
    }
    vocabulary.index_words();

    // Inverse document frequency over the training images.
    std::vector<int> documents(vocabulary.words_.size(), 0);
    int num_images = 0;
    for (const cv::Mat& image : images) {
        if (image.empty()) continue;
        ++num_images;
        std::set<uint32_t> seen;
        for (int r = 0; r < image.rows; ++r) seen.insert(vocabulary.word(image.ptr<uint8_t>(r)));
        for (uint32_t w : seen) ++documents[w];
    }
    for (size_t w = 0; w < vocabulary.words_.size(); ++w)
        nodes[vocabulary.words_[w]].weight =
            documents[w] > 0 ? static_cast<float>(std::log(static_cast<double>(num_images) / documents[w])) : 0.f;

    // The fingerprint is the checksum of the saved payload.
    const std::string payload = vocabulary.payload();
    vocabulary.fingerprint_ = fnv1a(payload.data(), payload.size());
    return vocabulary;
}

std::string Vocabulary::payload() const {
    std::string out;
    out.reserve(nodes_.size() * kNodeBytes);
    for (const Node& node : nodes_) {
        out.append(reinterpret_cast<const char*>(node.descriptor), 32);
        put(out, node.first_child);
        put(out, node.num_children);
        put(out, node.level);
        put(out, uint8_t{0});
        put(out, node.word);
        put(out, node.parent);
        put(out, node.weight);
    }
    return out;
}

void Vocabulary::index_words() {
    words_.clear();
    for (uint32_t i = 0; i < nodes_.size(); ++i) {
        if (i == 0 || nodes_[i].num_children > 0) continue;
        nodes_[i].word = static_cast<int32_t>(words_.size());
        words_.push_back(i);
    }
}

void Vocabulary::save(const std::string& path) const {
    if (empty()) throw InputError("cannot save an empty vocabulary");
    write_file_atomically(path, [this](std::ostream& out) {
        const std::string payload = this->payload();
        std::string header(kMagic, 8);
        put(header, kFormatVersion);
        put(header, static_cast<uint32_t>(branching_));
        put(header, static_cast<uint32_t>(depth_));
        put(header, static_cast<uint32_t>(nodes_.size()));
        put(header, static_cast<uint32_t>(words_.size()));
        put(header, static_cast<uint64_t>(payload.size()));
        put(header, fnv1a(payload.data(), payload.size()));
        out.write(header.data(), static_cast<std::streamsize>(header.size()));
        out.write(payload.data(), static_cast<std::streamsize>(payload.size()));
    });
}

Vocabulary Vocabulary::load(const std::string& path) {
    std::ifstream in(path, std::ios::binary);
    if (!in) throw InputError("vocabulary " + path + ": cannot open the file");
    std::string data((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    auto fail = [&path](const std::string& why) { return InputError("vocabulary " + path + ": " + why); };
    if (data.size() < kHeaderBytes || std::memcmp(data.data(), kMagic, 8) != 0)
        throw fail("not a semnav vocabulary (no SNVOCAB header)");
    ByteReader cursor(data.data() + 8, data.size() - 8, "vocabulary " + path);
    const uint32_t version = cursor.get<uint32_t>();
    if (version != kFormatVersion)
        throw fail("format version " + std::to_string(version) + ", this build reads version " +
                   std::to_string(kFormatVersion));
    const uint32_t branching = cursor.get<uint32_t>(), depth = cursor.get<uint32_t>();
    const uint32_t num_nodes = cursor.get<uint32_t>(), num_words = cursor.get<uint32_t>();
    const uint64_t payload_size = cursor.get<uint64_t>(), checksum = cursor.get<uint64_t>();
    if (branching < 2 || branching > 64 || depth < 1 || depth > 8 || num_nodes < 2 || num_words < 1 ||
        num_words >= num_nodes)
        throw fail("implausible header (branching " + std::to_string(branching) + ", depth " + std::to_string(depth) +
                   ", " + std::to_string(num_nodes) + " nodes, " + std::to_string(num_words) + " words)");
    if (payload_size != static_cast<uint64_t>(num_nodes) * kNodeBytes)
        throw fail("header sizes disagree (" + std::to_string(payload_size) + " payload bytes for " +
                   std::to_string(num_nodes) + " nodes)");
    if (data.size() - kHeaderBytes != payload_size)
        throw fail(data.size() - kHeaderBytes < payload_size ? "truncated (the file ends early)"
                                                             : "trailing bytes after the payload");
    const uint64_t actual = fnv1a(data.data() + kHeaderBytes, payload_size);
    if (actual != checksum) throw fail("checksum mismatch (the file is corrupted)");

    Vocabulary vocabulary;
    vocabulary.branching_ = static_cast<int>(branching);
    vocabulary.depth_ = static_cast<int>(depth);
    vocabulary.fingerprint_ = checksum;
    vocabulary.nodes_.resize(num_nodes);
    for (uint32_t i = 0; i < num_nodes; ++i) {
        Node& node = vocabulary.nodes_[i];
        cursor.bytes(node.descriptor, 32);
        node.first_child = cursor.get<uint32_t>();
        node.num_children = cursor.get<uint16_t>();
        node.level = cursor.get<uint8_t>();
        cursor.get<uint8_t>();  // padding
        node.word = cursor.get<int32_t>();
        node.parent = cursor.get<uint32_t>();
        node.weight = cursor.get<float>();
    }
    // Structure: children contiguous after their parent, each node one parent, leaves are
    // exactly the words, levels within depth. A checksum-valid file can still be foreign.
    std::vector<uint8_t> has_parent(num_nodes, 0);
    uint32_t leaves = 0;
    for (uint32_t i = 0; i < num_nodes; ++i) {
        const Node& node = vocabulary.nodes_[i];
        if (node.level > depth) throw fail("node " + std::to_string(i) + " is deeper than the tree");
        if (node.num_children == 0) {
            if (i == 0) throw fail("the root has no children");
            if (node.word != static_cast<int32_t>(leaves)) throw fail("word ids are not in leaf order");
            if (!std::isfinite(node.weight) || node.weight < 0) throw fail("a word weight is not a finite idf");
            ++leaves;
            continue;
        }
        if (node.word != -1 || node.num_children > branching || node.first_child <= i ||
            static_cast<uint64_t>(node.first_child) + node.num_children > num_nodes)
            throw fail("node " + std::to_string(i) + " has invalid children");
        for (uint32_t c = node.first_child; c < node.first_child + node.num_children; ++c) {
            const Node& child = vocabulary.nodes_[c];
            if (has_parent[c] || child.parent != i || child.level != node.level + 1)
                throw fail("node " + std::to_string(c) + " is not a proper child of node " + std::to_string(i));
            has_parent[c] = 1;
        }
    }
    for (uint32_t i = 1; i < num_nodes; ++i)
        if (!has_parent[i]) throw fail("node " + std::to_string(i) + " is not in the tree");
    if (leaves != num_words) throw fail("the header's word count disagrees with the tree");
    vocabulary.index_words();
    return vocabulary;
}

uint32_t Vocabulary::leaf(const uint8_t* descriptor, int stop_level, uint32_t* node_at_level) const {
    uint32_t node = 0;
    if (node_at_level) *node_at_level = 0;
    while (nodes_[node].num_children > 0) {
        const Node& parent = nodes_[node];
        uint32_t best = parent.first_child;
        int best_distance = 257;
        for (uint32_t c = parent.first_child; c < parent.first_child + parent.num_children; ++c) {
            const int d = hamming_distance(descriptor, nodes_[c].descriptor);
            if (d < best_distance) {
                best_distance = d;
                best = c;
            }
        }
        node = best;
        if (node_at_level && nodes_[node].level <= stop_level) *node_at_level = node;
    }
    return node;
}

uint32_t Vocabulary::word(const uint8_t* descriptor) const {
    if (empty()) throw InputError("the vocabulary is empty");
    return static_cast<uint32_t>(nodes_[leaf(descriptor, 0, nullptr)].word);
}

void Vocabulary::transform(const cv::Mat& descriptors, BowVector& bow, FeatureVector* features, int levels_up) const {
    bow.clear();
    if (features) features->clear();
    if (empty() || descriptors.empty()) return;
    const int stop_level = std::max(1, depth_ - levels_up);
    std::map<uint32_t, float> weights;
    for (int i = 0; i < descriptors.rows; ++i) {
        uint32_t node_at_level = 0;
        const Node& leaf_node = nodes_[leaf(descriptors.ptr<uint8_t>(i), stop_level, &node_at_level)];
        if (features) (*features)[node_at_level].push_back(i);
        if (leaf_node.weight > 0) weights[static_cast<uint32_t>(leaf_node.word)] += leaf_node.weight;
    }
    double total = 0;
    for (const auto& [word, weight] : weights) total += weight;
    bow.reserve(weights.size());
    for (const auto& [word, weight] : weights) bow.emplace_back(word, static_cast<float>(weight / total));
}

}  // namespace semnav
