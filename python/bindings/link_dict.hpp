// A link's parameters as a Python dict (profile and the keys of a `link:` section, coop/link_setup.hpp
// kLinkParamKeys): LinkParams.as_dict(), the scenario's link_description and what uvms-linkd and the HIL
// runner write into configurations and summaries.
#pragma once

#include <pybind11/pybind11.h>

#include "uvms/coop/link_model.hpp"

namespace uvms::python {

inline pybind11::dict linkParamsDict(const coop::LinkParams& p) {
  pybind11::dict d;
  d["profile"] = p.profile;
  d["rate_hz"] = p.rate_hz;
  d["bitrate_bps"] = p.bitrate_bps;
  d["latency_s"] = p.latency_s;
  d["jitter_s"] = p.jitter_s;
  d["loss"] = p.loss;
  d["burst"] = p.burst;
  d["tdma"] = p.tdma;
  d["seed"] = p.seed;
  return d;
}

}  // namespace uvms::python
