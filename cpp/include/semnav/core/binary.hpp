#pragma once
// Little helpers for semnav's binary files (vocabulary, map): appending plain values to a
// byte string, reading them back with bounds checks, and the FNV-1a checksum.
#include <cstdint>
#include <cstring>
#include <string>
#include <type_traits>

#include "semnav/core/error.hpp"

namespace semnav {

inline uint64_t fnv1a(const char* data, size_t size) {
    uint64_t hash = 1469598103934665603ull;
    for (size_t i = 0; i < size; ++i) {
        hash ^= static_cast<uint8_t>(data[i]);
        hash *= 1099511628211ull;
    }
    return hash;
}

template <typename T>
void put(std::string& out, T value) {
    static_assert(std::is_trivially_copyable_v<T>);
    out.append(reinterpret_cast<const char*>(&value), sizeof(T));
}

/// Reads values from a byte range; running past the end throws InputError("<what>: truncated").
class ByteReader {
public:
    ByteReader(const char* data, size_t size, std::string what) : p_(data), end_(data + size), what_(std::move(what)) {}
    template <typename T>
    T get() {
        static_assert(std::is_trivially_copyable_v<T>);
        T value;
        bytes(&value, sizeof(T));
        return value;
    }
    void bytes(void* out, size_t n) {
        if (static_cast<size_t>(end_ - p_) < n) throw InputError(what_ + ": truncated (the file ends early)");
        std::memcpy(out, p_, n);
        p_ += n;
    }
    size_t left() const { return static_cast<size_t>(end_ - p_); }

private:
    const char* p_;
    const char* end_;
    std::string what_;
};

}  // namespace semnav
