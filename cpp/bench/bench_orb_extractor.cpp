// Micro-benchmarks of the ORB extractor, stage by stage, beside OpenCV's ORB on the same frames.
//
//   semnav_bench_orb [FOLDER] [google-benchmark flags]    FOLDER: TUM layout (rgb.txt), default
//                                                         the shipped sample
//   semnav_bench_orb FOLDER --profile N                   extract N frames, ours and OpenCV's,
//                                                         once (for callgrind's counts)
//
// Every iteration takes the next frame of up to 100, so a stage's time is its mean over real
// frames; each stage gets exactly the input it gets inside OrbExtractor::extract.
#include <benchmark/benchmark.h>

#include <cstring>
#include <fstream>
#include <iostream>
#include <opencv2/core/utility.hpp>
#include <opencv2/features2d.hpp>
#include <opencv2/imgcodecs.hpp>
#include <string>

#include "semnav/camera/pinhole_camera.hpp"
#include "semnav/features/fast_grid.hpp"
#include "semnav/features/image_pyramid.hpp"
#include "semnav/features/keypoint_distribution.hpp"
#include "semnav/features/orb_descriptor.hpp"
#include "semnav/features/orb_extractor.hpp"

namespace {

using namespace semnav;

constexpr int kMaxFrames = 100;

std::vector<cv::Mat>& frames() {
    static std::vector<cv::Mat> images;
    return images;
}

void load_frames(const std::string& folder) {
    std::ifstream list(folder + "/rgb.txt");
    if (!list) throw std::runtime_error(folder + "/rgb.txt: cannot open");
    std::string line;
    while (std::getline(list, line) && static_cast<int>(frames().size()) < kMaxFrames) {
        if (line.empty() || line[0] == '#') continue;
        const std::string file = folder + "/" + line.substr(line.find(' ') + 1);
        cv::Mat gray = cv::imread(file, cv::IMREAD_GRAYSCALE);
        if (gray.empty()) throw std::runtime_error(file + ": cannot read");
        frames().push_back(gray);
    }
    if (frames().empty()) throw std::runtime_error(folder + ": no frames");
}

// Everything the stages hand each other, per frame, computed once by the real stages.
struct StageInputs {
    std::vector<cv::Mat> levels, blurred;
    std::vector<std::vector<cv::KeyPoint>> candidates;          // per level, FAST grid output
    std::vector<std::vector<cv::Point>> pixels;                 // per level, kept keypoints
    std::vector<std::vector<float>> angles;
    std::vector<Vec2> keypoints_px;                              // level-0 pixels
};

const std::vector<StageInputs>& stage_inputs() {
    static const std::vector<StageInputs> inputs = [] {
        const OrbConfig config;
        const ScalePyramid scales(config);
        OrbExtractor extractor(config);
        FastGridDetector fast;
        std::vector<StageInputs> all;
        for (const cv::Mat& gray : frames()) {
            StageInputs in;
            build_pyramid(gray, scales, in.levels);
            for (cv::Mat& level : in.levels) level = level.clone();  // own the buffers
            in.candidates.resize(config.num_levels);
            in.pixels.resize(config.num_levels);
            in.angles.resize(config.num_levels);
            for (int l = 0; l < config.num_levels; ++l) {
                fast.detect(in.levels[l], config.fast_threshold, config.fast_min_threshold, in.candidates[l]);
                for (const cv::KeyPoint& kp :
                     distribute_quadtree(in.candidates[l], cv::Rect2f(FastGridDetector::area(in.levels[l].size())),
                                         extractor.features_per_level()[l])) {
                    in.pixels[l].emplace_back(cvRound(kp.pt.x), cvRound(kp.pt.y));
                    in.angles[l].push_back(intensity_centroid_angle(in.levels[l], in.pixels[l].back().x,
                                                                    in.pixels[l].back().y));
                    in.keypoints_px.emplace_back(kp.pt.x * scales.scale[l], kp.pt.y * scales.scale[l]);
                }
            }
            blur_levels(in.levels, std::vector<bool>(in.levels.size(), true), in.blurred);
            all.push_back(std::move(in));
        }
        return all;
    }();
    return inputs;
}

// Out of line so callgrind counts OpenCV's ORB under one name of ours.
__attribute__((noinline)) void opencv_orb_frame(cv::ORB& orb, const cv::Mat& gray, std::vector<cv::KeyPoint>& keypoints,
                                                cv::Mat& descriptors) {
    orb.detectAndCompute(gray, cv::noArray(), keypoints, descriptors);
}

cv::Ptr<cv::ORB> opencv_orb() {
    // The yardstick: OpenCV's own ORB with the same count, levels, scale, edge and patch.
    const OrbConfig config;
    return cv::ORB::create(config.num_features, static_cast<float>(config.scale_factor), config.num_levels, 19, 0, 2,
                           cv::ORB::HARRIS_SCORE, 31, config.fast_threshold);
}

void set_items(benchmark::State& state) { state.SetItemsProcessed(state.iterations()); }

void BM_Extract(benchmark::State& state) {
    OrbExtractor extractor;
    std::vector<cv::KeyPoint> keypoints;
    cv::Mat descriptors;
    size_t i = 0;
    for (auto _ : state) {
        extractor.extract(frames()[i++ % frames().size()], keypoints, descriptors);
        benchmark::DoNotOptimize(descriptors.data);
    }
    set_items(state);
}

void BM_OpenCvOrb(benchmark::State& state) {
    const cv::Ptr<cv::ORB> orb = opencv_orb();
    std::vector<cv::KeyPoint> keypoints;
    cv::Mat descriptors;
    size_t i = 0;
    for (auto _ : state) {
        opencv_orb_frame(*orb, frames()[i++ % frames().size()], keypoints, descriptors);
        benchmark::DoNotOptimize(descriptors.data);
    }
    set_items(state);
}

void BM_Pyramid(benchmark::State& state) {
    const ScalePyramid scales{OrbConfig{}};
    std::vector<cv::Mat> levels;
    size_t i = 0;
    for (auto _ : state) {
        build_pyramid(frames()[i++ % frames().size()], scales, levels);
        benchmark::DoNotOptimize(levels.back().data);
    }
    set_items(state);
}

void BM_FastGrid(benchmark::State& state) {
    const OrbConfig config;
    FastGridDetector fast;
    std::vector<cv::KeyPoint> corners;
    size_t i = 0;
    for (auto _ : state) {
        for (const cv::Mat& level : stage_inputs()[i++ % frames().size()].levels)
            fast.detect(level, config.fast_threshold, config.fast_min_threshold, corners);
        benchmark::DoNotOptimize(corners.data());
    }
    set_items(state);
}

void BM_Distribution(benchmark::State& state) {
    const OrbExtractor extractor;
    QuadtreeDistributor distributor;
    std::vector<cv::KeyPoint> kept;
    size_t i = 0;
    for (auto _ : state) {
        const StageInputs& in = stage_inputs()[i++ % frames().size()];
        for (size_t l = 0; l < in.levels.size(); ++l) {
            distributor.distribute(in.candidates[l], cv::Rect2f(FastGridDetector::area(in.levels[l].size())),
                                   extractor.features_per_level()[l], kept);
            benchmark::DoNotOptimize(kept.data());
        }
    }
    set_items(state);
}

void BM_Orientation(benchmark::State& state) {
    size_t i = 0;
    float sum = 0;
    for (auto _ : state) {
        const StageInputs& in = stage_inputs()[i++ % frames().size()];
        for (size_t l = 0; l < in.levels.size(); ++l)
            for (const cv::Point& p : in.pixels[l]) sum += intensity_centroid_angle(in.levels[l], p.x, p.y);
    }
    benchmark::DoNotOptimize(sum);
    set_items(state);
}

void BM_Blur(benchmark::State& state) {
    std::vector<cv::Mat> blurred;
    size_t i = 0;
    for (auto _ : state) {
        const StageInputs& in = stage_inputs()[i++ % frames().size()];
        blur_levels(in.levels, std::vector<bool>(in.levels.size(), true), blurred);
        benchmark::DoNotOptimize(blurred.back().data);
    }
    set_items(state);
}

void BM_Descriptors(benchmark::State& state) {
    const OrbPattern& pattern = OrbPattern::opencv();
    cv::Mat descriptors(OrbConfig{}.num_features, 32, CV_8U);
    size_t i = 0;
    for (auto _ : state) {
        const StageInputs& in = stage_inputs()[i++ % frames().size()];
        int row = 0;
        for (size_t l = 0; l < in.levels.size(); ++l) {
            compute_orb_descriptors(in.blurred[l], in.pixels[l], in.angles[l], pattern, descriptors, row);
            row += static_cast<int>(in.pixels[l].size());
        }
        benchmark::DoNotOptimize(descriptors.data);
    }
    set_items(state);
}

void BM_Undistortion(benchmark::State& state) {
    // TUM fr1's colour camera: the strongest distortion among the supported datasets.
    PinholeCamera camera;
    camera.fx = 517.3, camera.fy = 516.5, camera.cx = 318.6, camera.cy = 255.3;
    camera.distortion = {0.2624, -0.9531, -0.0054, 0.0026, 1.1633};
    std::vector<Vec2> pixels;
    size_t i = 0;
    for (auto _ : state) {
        pixels = stage_inputs()[i++ % frames().size()].keypoints_px;
        camera.undistort(pixels);
        benchmark::DoNotOptimize(pixels.data());
    }
    set_items(state);
}

}  // namespace

BENCHMARK(BM_Extract)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_OpenCvOrb)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_Pyramid)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_FastGrid)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_Distribution)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_Orientation)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_Blur)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_Descriptors)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_Undistortion)->Unit(benchmark::kMillisecond);

int main(int argc, char** argv) {
    std::string folder = SEMNAV_SAMPLE_DIR;
    if (argc > 1 && argv[1][0] != '-') {
        folder = argv[1];
        --argc;
        ++argv;
        argv[0] = argv[-1];
    }
    cv::setNumThreads(1);  // one thread: OpenCV would split resize and blur rows over its pool
    try {
        load_frames(folder);
        if (argc == 3 && std::strcmp(argv[1], "--profile") == 0) {
            OrbExtractor extractor;
            std::vector<cv::KeyPoint> keypoints;
            cv::Mat descriptors;
            const int n = std::stoi(argv[2]);
            const cv::Ptr<cv::ORB> orb = opencv_orb();
            for (int i = 0; i < n; ++i) {
                extractor.extract(frames()[i % frames().size()], keypoints, descriptors);
                opencv_orb_frame(*orb, frames()[i % frames().size()], keypoints, descriptors);
            }
            std::cout << "extracted " << n << " frames, and with OpenCV's ORB\n";
            return 0;
        }
    } catch (const std::exception& e) {
        std::cerr << "error: " << e.what() << '\n';
        return 2;
    }
    stage_inputs();  // computed before any timing
    benchmark::Initialize(&argc, argv);
    benchmark::RunSpecifiedBenchmarks();
    benchmark::Shutdown();
    return 0;
}
