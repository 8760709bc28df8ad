#include "semnav/core/atomic_file.hpp"

#include <cstdio>
#include <fcntl.h>
#include <fstream>
#include <stdexcept>
#include <unistd.h>

namespace semnav {

void write_file_atomically(const std::string& path, const std::function<void(std::ostream&)>& write) {
    const std::string temporary = path + ".tmp." + std::to_string(::getpid());
    {
        std::ofstream out(temporary, std::ios::binary | std::ios::trunc);
        if (!out) throw std::runtime_error("cannot open " + temporary + " for writing");
        write(out);
        out.flush();
        if (!out) {
            std::remove(temporary.c_str());
            throw std::runtime_error("writing " + path + " failed (disk full?)");
        }
    }
    // The data must be on disk before the rename makes it the file: otherwise a power cut
    // right after could leave an empty file where the previous one was.
    const int fd = ::open(temporary.c_str(), O_RDONLY);
    if (fd >= 0) {
        ::fsync(fd);
        ::close(fd);
    }
    if (std::rename(temporary.c_str(), path.c_str()) != 0) {
        std::remove(temporary.c_str());
        throw std::runtime_error("cannot move " + temporary + " to " + path);
    }
}

}  // namespace semnav
