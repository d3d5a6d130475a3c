#pragma once

#include <string>

namespace snow {

/// The OpenVDB library version snow_core was built against, e.g. "10.0.1".
std::string openvdbVersion();

}  // namespace snow
