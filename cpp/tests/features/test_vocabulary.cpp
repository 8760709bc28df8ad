#include <gtest/gtest.h>

#include <cstdio>
#include <fstream>
#include <random>

#include "../synthetic.hpp"
#include "semnav/core/error.hpp"
#include "semnav/features/orb_extractor.hpp"
#include "semnav/features/vocabulary.hpp"

using namespace semnav;

namespace {

/// `clusters` random centre descriptors, each with `copies` noisy copies (up to 8 bits flipped).
std::vector<cv::Mat> clustered_images(int clusters, int copies, uint32_t seed, cv::Mat* centres_out = nullptr) {
    std::mt19937 rng(seed);
    std::uniform_int_distribution<int> byte(0, 255), bit(0, 255), flips(0, 8);
    cv::Mat centres(clusters, 32, CV_8U);
    for (int r = 0; r < clusters; ++r)
        for (int c = 0; c < 32; ++c) centres.at<uint8_t>(r, c) = static_cast<uint8_t>(byte(rng));
    std::vector<cv::Mat> images;
    for (int copy = 0; copy < copies; ++copy) {
        cv::Mat image = centres.clone();
        for (int r = 0; r < clusters; ++r)
            for (int f = flips(rng); f > 0; --f) {
                const int b = bit(rng);
                image.at<uint8_t>(r, b >> 3) ^= static_cast<uint8_t>(1 << (b & 7));
            }
        images.push_back(image);
    }
    if (centres_out) *centres_out = centres;
    return images;
}

cv::Mat orb_of(const cv::Mat& gray) {
    OrbExtractor extractor;
    std::vector<cv::KeyPoint> keypoints;
    cv::Mat descriptors;
    extractor.extract(gray, keypoints, descriptors);
    return descriptors;
}

std::string temp_path(const std::string& name) { return ::testing::TempDir() + name; }

}  // namespace

TEST(Vocabulary, EachClusterIsOneWordAndADescriptorFindsItsOwn) {
    cv::Mat centres;
    const std::vector<cv::Mat> images = clustered_images(10, 30, 3, &centres);
    Vocabulary::TrainOptions options;
    options.branching = 10;
    options.depth = 1;
    const Vocabulary vocabulary = Vocabulary::train(images, options);
    ASSERT_EQ(vocabulary.num_words(), 10u);
    std::set<uint32_t> words;
    for (int r = 0; r < 10; ++r) {
        const uint32_t word = vocabulary.word(centres.ptr<uint8_t>(r));
        words.insert(word);
        for (const cv::Mat& image : images) EXPECT_EQ(vocabulary.word(image.ptr<uint8_t>(r)), word) << "cluster " << r;
    }
    EXPECT_EQ(words.size(), 10u);  // different clusters, different words
}

TEST(Vocabulary, AnImageScoresHighestAgainstItselfAndASmallShift) {
    std::vector<cv::Mat> textures, descriptors;
    for (uint32_t seed = 1; seed <= 6; ++seed) {
        textures.push_back(test::make_texture(640, 480, seed));
        descriptors.push_back(orb_of(textures.back()));
    }
    Vocabulary::TrainOptions options;
    options.depth = 3;
    const Vocabulary vocabulary = Vocabulary::train(descriptors, options);
    std::vector<BowVector> bows(descriptors.size());
    for (size_t i = 0; i < descriptors.size(); ++i) vocabulary.transform(descriptors[i], bows[i]);
    for (size_t i = 0; i < bows.size(); ++i) {
        EXPECT_NEAR(bow_score(bows[i], bows[i]), 1.0, 1e-5);
        // A view shifted by 40 pixels of the same texture ranks its image first.
        const cv::Mat shifted = textures[i](cv::Rect(40, 20, 600, 460)).clone();
        BowVector query;
        FeatureVector direct;
        vocabulary.transform(orb_of(shifted), query, &direct, kBowLevelsUp);
        EXPECT_FALSE(direct.empty());
        size_t best = 0;
        for (size_t j = 1; j < bows.size(); ++j)
            if (bow_score(query, bows[j]) > bow_score(query, bows[best])) best = j;
        EXPECT_EQ(best, i);
        for (size_t j = 0; j < bows.size(); ++j)
            if (j != i) EXPECT_GT(bow_score(query, bows[i]), bow_score(query, bows[j]) + 0.05);
    }
}

TEST(Vocabulary, SaveLoadRoundTripKeepsEveryWord) {
    const std::vector<cv::Mat> images = clustered_images(200, 5, 9);
    Vocabulary::TrainOptions options;
    options.depth = 3;
    const Vocabulary vocabulary = Vocabulary::train(images, options);
    const std::string path = temp_path("round_trip.vocab");
    vocabulary.save(path);
    const Vocabulary loaded = Vocabulary::load(path);
    EXPECT_EQ(loaded.num_words(), vocabulary.num_words());
    EXPECT_EQ(loaded.fingerprint(), vocabulary.fingerprint());
    for (const cv::Mat& image : images)
        for (int r = 0; r < image.rows; ++r) {
            ASSERT_EQ(loaded.word(image.ptr<uint8_t>(r)), vocabulary.word(image.ptr<uint8_t>(r)));
        }
    for (uint32_t w = 0; w < vocabulary.num_words(); ++w) EXPECT_FLOAT_EQ(loaded.idf(w), vocabulary.idf(w));
}

TEST(Vocabulary, DamagedFilesAreRefusedWithTheReason) {
    const Vocabulary vocabulary = Vocabulary::train(clustered_images(50, 4, 5), {});
    const std::string path = temp_path("good.vocab");
    vocabulary.save(path);
    std::ifstream in(path, std::ios::binary);
    const std::string good((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    auto expect_refused = [](const std::string& bytes, const std::string& why) {
        const std::string bad = temp_path("bad.vocab");
        std::ofstream(bad, std::ios::binary) << bytes;
        try {
            Vocabulary::load(bad);
            ADD_FAILURE() << "accepted a file that should fail with: " << why;
        } catch (const InputError& e) {
            EXPECT_NE(std::string(e.what()).find(why), std::string::npos) << e.what();
        }
    };
    expect_refused(good.substr(0, good.size() - 7), "truncated");
    expect_refused(good + "xx", "trailing");
    std::string flipped = good;
    flipped[good.size() / 2] ^= 0x10;
    expect_refused(flipped, "checksum");
    std::string other_version = good;
    other_version[8] = 9;
    expect_refused(other_version, "version 9");
    expect_refused("ORBVOC text vocabulary", "not a semnav vocabulary");
    expect_refused("", "not a semnav vocabulary");
    EXPECT_THROW(Vocabulary::load(temp_path("missing.vocab")), InputError);
}
