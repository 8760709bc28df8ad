#pragma once
#include <functional>
#include <ostream>
#include <string>

namespace semnav {

/// Writes `path` through a temporary file in the same folder that is renamed over it only
/// once `write` has finished and the data is flushed, so a crash never leaves a half file.
/// Throws std::runtime_error naming the path on failure.
void write_file_atomically(const std::string& path, const std::function<void(std::ostream&)>& write);

}  // namespace semnav
