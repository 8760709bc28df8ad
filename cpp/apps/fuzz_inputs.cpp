// Mutation fuzzing of the C++ input surface, meant to run under ASan/UBSan (`make fuzz`):
// image files (colour JPEG and PNG, 16-bit depth PNG), TUM trajectory text, bag-of-words
// vocabulary and saved map files (a quarter of the cases each), and camera / tracking settings, each mutated and fed to the same functions semnav uses, then decoded
// frames tracked. Any memory error or undefined behaviour aborts the run (the sanitizers'
// halt_on_error); an InputError is the expected answer to bad input and is counted.
//
//   semnav_fuzz_inputs SAMPLE_FOLDER CASES SEED
#include <unistd.h>

#include <array>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <iostream>
#include <map>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include "semnav/core/error.hpp"
#include "semnav/core/log.hpp"
#include "semnav/features/orb_extractor.hpp"
#include "semnav/features/vocabulary.hpp"
#include "semnav/io/image_io.hpp"
#include "semnav/io/trajectory.hpp"
#include "semnav/system/system.hpp"

using namespace semnav;

namespace {

std::vector<uint8_t> file_bytes(const std::string& path) { return read_image_file(path); }

std::string text_of(const std::string& path) {
    std::ifstream in(path);
    std::stringstream s;
    s << in.rdbuf();
    return s.str();
}

void write_bytes(const std::string& path, const std::vector<uint8_t>& bytes) {
    std::ofstream(path, std::ios::binary | std::ios::trunc)
        .write(reinterpret_cast<const char*>(bytes.data()), static_cast<std::streamsize>(bytes.size()));
}

std::vector<uint8_t> mutate(std::vector<uint8_t> b, std::mt19937_64& rng) {
    auto pick = [&](size_t n) { return n ? static_cast<size_t>(rng() % n) : 0; };
    const int op = static_cast<int>(rng() % 7);
    if (b.empty()) return {static_cast<uint8_t>(rng())};
    if (op == 0) {
        for (int k = 0, n = 1 + int(rng() % 8); k < n; ++k) b[pick(b.size())] ^= uint8_t(1u << (rng() % 8));
    } else if (op == 1) {
        b.resize(pick(b.size()));
    } else if (op == 2) {
        const size_t i = pick(b.size());
        for (size_t j = i; j < std::min(b.size(), i + 1 + pick(64)); ++j) b[j] = uint8_t(rng());
    } else if (op == 3) {
        std::vector<uint8_t> extra(1 + pick(64));
        for (auto& x : extra) x = uint8_t(rng());
        b.insert(b.begin() + long(pick(b.size() + 1)), extra.begin(), extra.end());
    } else if (op == 4) {
        const size_t i = pick(b.size()), n = std::min(b.size() - i, 1 + pick(256));
        std::vector<uint8_t> block(b.begin() + long(i), b.begin() + long(i + n));
        for (int k = 0, r = 1 + int(rng() % 3); k < r; ++k) b.insert(b.begin() + long(i), block.begin(), block.end());
    } else if (op == 5) {
        const size_t i = pick(b.size());
        std::fill(b.begin() + long(i), b.begin() + long(std::min(b.size(), i + 1 + pick(512))), 0);
    } else {
        for (int k = 0, n = 1 + int(rng() % 8); k < n; ++k) b[pick(b.size())] = std::array<uint8_t, 4>{0, 0xFF, 0x7F, 0x80}[rng() % 4];
    }
    return b;
}

double extreme(std::mt19937_64& rng, double normal) {
    static const std::array<double, 10> values{0.0, -1.0, 1e308, -1e308, NAN, INFINITY, 1e-300, 2147483648.0, 0.5, 1e5};
    return rng() % 12 == 0 ? values[rng() % values.size()] : normal;
}

int extreme_int(std::mt19937_64& rng, int normal) {
    static const std::array<int, 7> values{0, -1, 1, 2147483647, -2147483647, 65536, 7};
    return rng() % 12 == 0 ? values[rng() % values.size()] : normal;
}

SystemConfig base_config() {
    SystemConfig c;
    c.camera.fx = c.camera.fy = 525.505;
    c.camera.cx = 320, c.camera.cy = 240;
    c.deterministic = true;
    return c;
}

cv::Mat depth_metres(const cv::Mat& raw) {
    cv::Mat metres;
    if (raw.type() == CV_16UC1) raw.convertTo(metres, CV_32F, 1.0 / 5000.0);
    else metres = raw.clone();
    cv::patchNaNs(metres, 0.0);
    return metres;
}

// Tracks one frame pair on a fresh system; every failure must be an InputError.
void track(const SystemConfig& config, const cv::Mat& rgb, const cv::Mat& depth) {
    System system(config);
    system.track(1.0, rgb, depth);
    system.track(1.033, rgb, depth);
}

}  // namespace

int main(int argc, char** argv) {
    if (argc != 4) {
        std::cerr << "usage: semnav_fuzz_inputs SAMPLE_FOLDER CASES SEED\n";
        return 2;
    }
    set_log_level(LogLevel::Error);
    const std::string sample = argv[1];
    const long cases = std::stol(argv[2]);
    std::mt19937_64 rng(std::stoull(argv[3]));
    const std::string tmp = "/tmp/semnav_fuzz_" + std::to_string(::getpid());

    const std::vector<uint8_t> jpeg = file_bytes(sample + "/rgb/1000.000000.jpg");
    const std::vector<uint8_t> depth_png = file_bytes(sample + "/depth/1000.000000.png");
    const cv::Mat rgb0 = read_rgb(sample + "/rgb/1000.000000.jpg");
    const cv::Mat depth0 = depth_metres(read_depth_raw(sample + "/depth/1000.000000.png"));
    std::vector<uint8_t> rgb_png;
    cv::Mat bgr;
    cv::cvtColor(rgb0, bgr, cv::COLOR_RGB2BGR);
    cv::imencode(".png", bgr, rgb_png);
    std::string trajectory = text_of(sample + "/groundtruth.txt");
    trajectory.resize(trajectory.rfind('\n', 4000) + 1);  // whole lines
    const SystemConfig config = base_config();
    // A small vocabulary of the sample image's own features, saved as semnav saves one.
    cv::Mat gray, descriptors;
    cv::cvtColor(rgb0, gray, cv::COLOR_RGB2GRAY);
    std::vector<cv::KeyPoint> keypoints;
    OrbExtractor().extract(gray, keypoints, descriptors);
    Vocabulary::TrainOptions small;
    small.depth = 3;
    Vocabulary::train({descriptors}, small).save(tmp + ".vocab");
    const std::vector<uint8_t> vocabulary = file_bytes(tmp + ".vocab");
    // A one-keyframe map of the sample frame, made with that vocabulary.
    SystemConfig with_vocabulary = config;
    with_vocabulary.vocabulary = tmp + ".vocab";
    {
        System system(with_vocabulary);
        system.track(1.0, rgb0, depth0);
        system.save_map(tmp + ".map");
    }
    const std::vector<uint8_t> map_file = file_bytes(tmp + ".map");
    {
        System check(with_vocabulary);  // the unmutated file loads, or the cases mean nothing
        check.load_map(tmp + ".map");
    }
    std::remove((tmp + ".map").c_str());

    const std::array<const char*, 12> kinds{"rgb_jpeg",   "rgb_png",    "depth_png",  "trajectory",
                                            "settings",   "depth_values", "vocabulary", "vocabulary",
                                            "vocabulary", "map",        "map",        "map"};
    std::map<std::string, std::array<long, 3>> counts;  // accepted, refused, tracked
    for (long i = 0; i < cases; ++i) {
        const int kind = static_cast<int>(i % long(kinds.size()));
        auto& c = counts[kinds[kind]];
        try {
            if (kind <= 1) {
                write_bytes(tmp, mutate(kind == 0 ? jpeg : rgb_png, rng));
                const cv::Mat rgb = read_rgb(tmp);
                ++c[0];
                if (rgb.size() == depth0.size()) track(config, rgb, depth0), ++c[2];
            } else if (kind == 2) {
                write_bytes(tmp, mutate(depth_png, rng));
                const cv::Mat depth = depth_metres(read_depth_raw(tmp));
                ++c[0];
                if (depth.size() == rgb0.size()) track(config, rgb0, depth), ++c[2];
            } else if (kind == 3) {
                write_bytes(tmp, mutate(std::vector<uint8_t>(trajectory.begin(), trajectory.end()), rng));
                try {
                    read_tum_trajectory(tmp);
                    ++c[0];
                } catch (const std::runtime_error&) {
                    ++c[1];  // the reader's own error, naming file and line
                }
            } else if (kind >= 9) {
                std::vector<uint8_t> bytes = mutate(map_file, rng);
                constexpr size_t kChecksumAt = 60, kPayloadAt = 68;  // see io/map_file.cpp
                if (kind >= 10 && bytes.size() >= kPayloadAt) {
                    uint64_t hash = 1469598103934665603ull;
                    for (size_t k = kPayloadAt; k < bytes.size(); ++k) hash = (hash ^ bytes[k]) * 1099511628211ull;
                    std::memcpy(bytes.data() + kChecksumAt, &hash, 8);
                }
                write_bytes(tmp, bytes);
                System system(with_vocabulary);
                system.load_map(tmp);
                ++c[0];
                system.track(2.0, rgb0, depth0);  // a loaded map must be trackable
                ++c[2];
            } else if (kind >= 6) {
                std::vector<uint8_t> bytes = mutate(vocabulary, rng);
                // Two in three with the checksum made to match, so the tree checks behind it
                // (child ranges, levels, words) meet the mutations too.
                constexpr size_t kChecksumAt = 36, kPayloadAt = 44;
                if (kind >= 7 && bytes.size() >= kPayloadAt) {
                    uint64_t hash = 1469598103934665603ull;
                    for (size_t k = kPayloadAt; k < bytes.size(); ++k) hash = (hash ^ bytes[k]) * 1099511628211ull;
                    std::memcpy(bytes.data() + kChecksumAt, &hash, 8);
                }
                write_bytes(tmp, bytes);
                const Vocabulary loaded = Vocabulary::load(tmp);
                ++c[0];
                BowVector bow;
                FeatureVector direct;
                loaded.transform(descriptors, bow, &direct, kBowLevelsUp);  // a loaded tree must be walkable
                ++c[2];
            } else if (kind == 5) {
                // Depth as an API caller may pass it: NaN, infinite, negative or huge values.
                cv::Mat depth = depth0.clone();
                static const std::array<float, 6> odd{NAN, INFINITY, -INFINITY, -1.0f, 1e30f, 1e-30f};
                for (int k = 0, n = 1 + int(rng() % 20000); k < n; ++k)
                    depth.at<float>(int(rng() % depth.rows), int(rng() % depth.cols)) = odd[rng() % odd.size()];
                ++c[0];
                track(config, rgb0, depth), ++c[2];
            } else {
                SystemConfig s = config;
                s.camera.width = extreme_int(rng, 640), s.camera.height = extreme_int(rng, 480);
                s.camera.fx = extreme(rng, 525.5), s.camera.cx = extreme(rng, 320), s.camera.cy = extreme(rng, 240);
                for (double& d : s.camera.distortion) d = extreme(rng, 0.0);
                s.orb.num_features = extreme_int(rng, 1000), s.orb.num_levels = extreme_int(rng, 8);
                s.orb.scale_factor = extreme(rng, 1.2), s.orb.fast_threshold = extreme_int(rng, 20);
                s.depth.min_depth = extreme(rng, 0.2), s.depth.max_depth = extreme(rng, 6.0);
                s.depth.border_fraction = extreme(rng, 0.1);
                s.tracking.min_init_features = extreme_int(rng, 500), s.tracking.min_inliers = extreme_int(rng, 30);
                s.validate();
                ++c[0];
                if (s.camera.width == 640 && s.camera.height == 480) track(s, rgb0, depth0), ++c[2];
            }
        } catch (const InputError&) {
            ++c[1];
        }
    }
    std::remove(tmp.c_str());
    std::remove((tmp + ".vocab").c_str());
    std::cout << "| input kind | cases | accepted | refused (InputError) | of them used (tracked, or a vocabulary walked) |\n"
                 "|---|---|---|---|---|\n";
    long total = 0;
    for (const auto& [kind, c] : counts) {
        const long n = c[0] + c[1];
        total += n;
        std::cout << "| " << kind << " | " << n << " | " << c[0] << " | " << c[1] << " | " << c[2] << " |\n";
    }
    std::cout << "| **all** | **" << total << "** | | | |\n";
    return 0;
}
