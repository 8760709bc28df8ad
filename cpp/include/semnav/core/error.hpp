#pragma once
#include <stdexcept>
#include <string>

namespace semnav {

/// Raised for bad input (images, configs, files); the message names the problem.
class InputError : public std::runtime_error {
public:
    explicit InputError(const std::string& what) : std::runtime_error(what) {}
};

}  // namespace semnav
