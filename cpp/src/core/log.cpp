#include "semnav/core/log.hpp"

#include <atomic>
#include <iostream>
#include <mutex>

namespace semnav {
namespace {
struct LogState {
    std::mutex mutex;
    LogSink sink;
    std::atomic<int> level{static_cast<int>(LogLevel::Warning)};
};
LogState& state() {
    static LogState s;
    return s;
}
const char* name(LogLevel level) {
    switch (level) {
        case LogLevel::Debug: return "debug";
        case LogLevel::Info: return "info";
        case LogLevel::Warning: return "warning";
        default: return "error";
    }
}
}  // namespace

void set_log_sink(LogSink sink) {
    std::lock_guard<std::mutex> lock(state().mutex);
    state().sink = std::move(sink);
}

void set_log_level(LogLevel level) { state().level = static_cast<int>(level); }

bool log_enabled(LogLevel level) { return static_cast<int>(level) >= state().level; }

void log(LogLevel level, const std::string& message) {
    if (static_cast<int>(level) < state().level) return;
    std::lock_guard<std::mutex> lock(state().mutex);
    if (state().sink) {
        state().sink(level, message);
    } else {
        std::cerr << "[semnav " << name(level) << "] " << message << '\n';
    }
}

}  // namespace semnav
