// The strict configuration reader lives in core (uvms/core/config_map.hpp); these names keep the task,
// control, simulation and cooperation code that spells them tasks::ConfigMap compiling unchanged.
#pragma once
#include "uvms/core/config_map.hpp"

namespace uvms::tasks {

using uvms::ConfigError;
using uvms::ConfigMap;
using uvms::loadYamlFile;
using uvms::loadYamlString;

}  // namespace uvms::tasks
