// Runs the tracker on a TUM-layout folder from C++ alone, for profilers and sanitizers:
//   semnav_run_tum FOLDER FX FY CX CY DEPTH_SCALE [MAX_FRAMES]
// SEMNAV_THREADED=1: local mapping on its thread (else deterministic); SEMNAV_VOCABULARY=FILE:
// place recognition (relocalisation over the atlas, merges, loop closing) with that vocabulary.
#include <algorithm>
#include <cstdlib>
#include <fstream>
#include <iostream>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <sstream>
#include <vector>

#include "semnav/system/system.hpp"

int main(int argc, char** argv) {
    if (argc < 7) {
        std::cerr << "usage: " << argv[0] << " FOLDER FX FY CX CY DEPTH_SCALE [MAX_FRAMES]\n";
        return 2;
    }
    const std::string folder = argv[1];
    semnav::SystemConfig config;
    config.camera.fx = std::stod(argv[2]);
    config.camera.fy = std::stod(argv[3]);
    config.camera.cx = std::stod(argv[4]);
    config.camera.cy = std::stod(argv[5]);
    const double depth_scale = std::stod(argv[6]);
    const long max_frames = argc > 7 ? std::stol(argv[7]) : -1;
    config.deterministic = std::getenv("SEMNAV_THREADED") == nullptr;
    if (const char* vocabulary = std::getenv("SEMNAV_VOCABULARY")) config.vocabulary = vocabulary;
    std::ifstream list(folder + "/associations.txt");
    if (!list) {
        std::cerr << folder << "/associations.txt: cannot open\n";
        return 1;
    }
    try {
        semnav::System system(config);
        std::string line;
        long count = 0;
        while (std::getline(list, line) && (max_frames < 0 || count < max_frames)) {
            if (line.empty() || line[0] == '#') continue;
            std::istringstream fields(line);
            double t_rgb, t_depth;
            std::string rgb_file, depth_file;
            fields >> t_rgb >> rgb_file >> t_depth >> depth_file;
            cv::Mat bgr = cv::imread(folder + "/" + rgb_file, cv::IMREAD_COLOR);
            cv::Mat raw = cv::imread(folder + "/" + depth_file, cv::IMREAD_UNCHANGED);
            if (bgr.empty() || raw.empty()) {
                std::cerr << "cannot read frame " << rgb_file << '\n';
                return 1;
            }
            cv::Mat rgb, depth;
            cv::cvtColor(bgr, rgb, cv::COLOR_BGR2RGB);
            raw.convertTo(depth, CV_32F, 1.0 / depth_scale);
            system.track(t_rgb, rgb, depth);
            ++count;
        }
        system.finish();
        const semnav::RunStats stats = system.stats();
        std::cout << "frames " << stats.frames << " tracked " << stats.tracked << " lost " << stats.lost
                  << " keyframes " << stats.keyframes << " points " << stats.map_points << " loops "
                  << stats.loops_closed << " merges " << stats.maps_merged << '\n';
        // Per-frame stage times, for comparing builds on the same frames.
        for (const char* stage : {"orb", "track_total"}) {
            const auto found = stats.timings_ms.find(stage);
            if (found == stats.timings_ms.end() || found->second.empty()) continue;
            std::vector<double> ms = found->second;
            std::sort(ms.begin(), ms.end());
            std::cout << "ms " << stage << " median " << ms[ms.size() / 2] << " p95 "
                      << ms[std::min(ms.size() - 1, ms.size() * 95 / 100)] << '\n';
        }
        semnav::write_tum_trajectory("trajectory_cpp.txt", system.trajectory());
    } catch (const std::exception& e) {
        std::cerr << "error: " << e.what() << '\n';
        return 1;
    }
    return 0;
}
