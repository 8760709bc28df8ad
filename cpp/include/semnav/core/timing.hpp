#pragma once
#include <chrono>
#include <map>
#include <string>
#include <vector>

namespace semnav {

/// Per-stage wall-clock durations of a run, in milliseconds, for the run report.
class StageTimings {
public:
    void add(const std::string& stage, double ms) { samples_[stage].push_back(ms); }
    const std::map<std::string, std::vector<double>>& samples() const { return samples_; }

private:
    std::map<std::string, std::vector<double>> samples_;
};

/// Measures from construction to stop() (or destruction) and records into a StageTimings.
class ScopedTimer {
public:
    ScopedTimer(StageTimings& timings, std::string stage)
        : timings_(&timings), stage_(std::move(stage)), start_(Clock::now()) {}
    ~ScopedTimer() { stop(); }
    double stop() {
        if (!timings_) return 0.0;
        const double ms =
            std::chrono::duration<double, std::milli>(Clock::now() - start_).count();
        timings_->add(stage_, ms);
        timings_ = nullptr;
        return ms;
    }

private:
    using Clock = std::chrono::steady_clock;
    StageTimings* timings_;
    std::string stage_;
    Clock::time_point start_;
};

}  // namespace semnav
