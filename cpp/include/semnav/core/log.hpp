#pragma once
#include <functional>
#include <string>

namespace semnav {

enum class LogLevel { Debug = 0, Info = 1, Warning = 2, Error = 3 };

/// Receiver for log lines; the Python layer installs one that forwards to `logging`.
using LogSink = std::function<void(LogLevel, const std::string&)>;

/// Replace the process-wide sink (default: stderr for warnings and errors). Thread-safe.
void set_log_sink(LogSink sink);
void set_log_level(LogLevel level);
void log(LogLevel level, const std::string& message);
/// Whether `level` would be emitted (guards building expensive messages).
bool log_enabled(LogLevel level);

}  // namespace semnav
