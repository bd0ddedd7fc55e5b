// Anchors the core component in the library (status.hpp is header-only).
#include "uvms/core/status.hpp"

namespace uvms {
static_assert(toString(Status::Ok)[0] == 'o', "status names are compile-time constants");
}  // namespace uvms
