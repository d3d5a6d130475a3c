#include "snow_core/version.h"

#include <openvdb/openvdb.h>

namespace snow {

std::string openvdbVersion() { return openvdb::getLibraryVersionString(); }

}  // namespace snow
