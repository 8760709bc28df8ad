#pragma once
#include <chrono>
#include <map>
#include <mutex>
#include <string>
#include <vector>

namespace semnav {

/// Per-stage wall-clock durations of a run, in milliseconds, for the run report. Thread-safe:
/// the run's statistics may be read while tracking records into it.
class StageTimings {
public:
    void add(const std::string& stage, double ms) {
        std::lock_guard<std::mutex> lock(mutex_);
        samples_[stage].push_back(ms);
    }
    std::map<std::string, std::vector<double>> samples() const {
        std::lock_guard<std::mutex> lock(mutex_);
        return samples_;
    }

private:
    mutable std::mutex mutex_;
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
