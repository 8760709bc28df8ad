#include <gtest/gtest.h>

#include "semnav/core/error.hpp"
#include "semnav/semantics/label_votes.hpp"

using namespace semnav;

TEST(LabelVotes, MostFrequentClassOnceItHasEnoughVotesAndAMajority) {
    LabelFusionConfig config;  // 3 votes, half of all
    LabelVotes votes;
    EXPECT_EQ(votes.label(config), kUnclassified);
    votes.add(4, 1);
    votes.add(4, 1);
    EXPECT_EQ(votes.label(config), kUnclassified);  // two votes are not enough
    votes.add(4, 1);
    EXPECT_EQ(votes.label(config), 4);
    votes.add(7, 1), votes.add(7, 1), votes.add(7, 1), votes.add(7, 1);
    EXPECT_EQ(votes.label(config), 7);  // 4 of 7
    votes.add(1, 1), votes.add(1, 1);
    EXPECT_EQ(votes.label(config), kUnclassified);  // 4 of 9: no majority
}

TEST(LabelVotes, UnclassifiedNeverVotesOrWins) {
    LabelFusionConfig config;
    config.min_votes = 1;
    LabelVotes votes;
    for (int i = 0; i < 10; ++i) votes.add(kUnclassified, 1);
    votes.add(2, 1);
    EXPECT_EQ(votes.total(), 1);
    EXPECT_EQ(votes.label(config), 2);
}

TEST(LabelVotes, RemoveTakesBackAVoteAndMergeAddsAnothersVotes) {
    LabelFusionConfig config;
    config.min_votes = 1;
    LabelVotes a, b;
    a.add(3, 0.9f), a.add(5, 1.5f);
    a.remove(3, 0.9f);
    EXPECT_EQ(a.label(config), 5);
    a.remove(5, 1.5f);
    EXPECT_EQ(a.total(), 0);
    EXPECT_TRUE(a.counts().empty());
    b.add(6, 2);
    a.merge(b);
    EXPECT_EQ(a.label(config), 6);
}

TEST(LabelFusionConfig, RefusesUnusableThresholds) {
    LabelFusionConfig config;
    config.min_ratio = 0;
    EXPECT_THROW(config.validate(), InputError);
    config = {};
    config.min_confidence = 1.0;
    EXPECT_THROW(config.validate(), InputError);
}
