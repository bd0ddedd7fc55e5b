// Python bindings of the link model (uvms._core.coop; cpp/include/uvms/coop/link_model.hpp): the one
// model of slow, late and lossy links, used inside the simulator and by a bridge process between
// real agents. Invalid parameters (std::invalid_argument) arrive in Python as ValueError.
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include "link_dict.hpp"
#include "uvms/coop/link_model.hpp"
#include "uvms/coop/link_setup.hpp"

namespace py = pybind11;

namespace uvms::python {

namespace {

using namespace uvms::coop;

py::dict modelCountersDict(const LinkModelCounters& c) {
  py::dict d;
  d["sent"] = c.sent;
  d["bytes"] = c.bytes;
  d["air_time_s"] = c.air_time_s;
  d["copies"] = c.copies;
  d["delivered"] = c.delivered;
  d["lost"] = c.lost;
  d["loss_bursts"] = c.loss_bursts;
  d["lost_in_burst"] = c.lost_in_burst;
  d["rejected"] = c.rejected;
  d["rejected_invalid"] = c.rejected_invalid;
  d["rejected_not_own_slot"] = c.rejected_not_own_slot;
  d["rejected_not_due"] = c.rejected_not_due;
  d["rejected_already_sent"] = c.rejected_already_sent;
  d["rejected_busy"] = c.rejected_busy;
  d["rejected_slot_overrun"] = c.rejected_slot_overrun;
  return d;
}

std::string paramsRepr(const LinkParams& p) {
  return "LinkParams(profile='" + p.profile +
         "', rate_hz=" + py::repr(py::float_(p.rate_hz)).cast<std::string>() +
         ", bitrate_bps=" + py::repr(py::float_(p.bitrate_bps)).cast<std::string>() +
         ", latency_s=" + py::repr(py::float_(p.latency_s)).cast<std::string>() +
         ", jitter_s=" + py::repr(py::float_(p.jitter_s)).cast<std::string>() +
         ", loss=" + py::repr(py::float_(p.loss)).cast<std::string>() +
         ", burst=" + py::repr(py::float_(p.burst)).cast<std::string>() +
         ", tdma=" + (p.tdma ? "True" : "False") + ", seed=" + std::to_string(p.seed) + ")";
}

}  // namespace

void bindLink(py::module_& m) {
  py::class_<LinkParams>(m, "LinkParams",
                         "Parameters of the link model (link_model.hpp; config/README.md, \"Inter-vehicle "
                         "link\"). The defaults are the ideal link; link_profile(name) gives a named profile")
      .def(py::init<>())
      .def_readwrite("profile", &LinkParams::profile, "The named profile that gave the defaults")
      .def_readwrite("rate_hz", &LinkParams::rate_hz,
                     "0: every control cycle; not TDMA: at most rate_hz transmissions per second per agent; "
                     "TDMA: slots per second on the shared channel")
      .def_readwrite("bitrate_bps", &LinkParams::bitrate_bps,
                     "0: no air time; else air time = 8 bytes / bitrate")
      .def_readwrite("latency_s", &LinkParams::latency_s,
                     "Arrival = end of air time + latency + U[0, jitter]")
      .def_readwrite("jitter_s", &LinkParams::jitter_s)
      .def_readwrite("loss", &LinkParams::loss, "Mean loss probability per message and receiver, [0, 1)")
      .def_readwrite(
          "burst", &LinkParams::burst,
          "Mean loss burst [messages]: 1 independent losses, else >= 1 / (1 - loss) (Gilbert chain)")
      .def_readwrite("tdma", &LinkParams::tdma, "One agent transmits per slot, round robin by agent index")
      .def_readwrite("seed", &LinkParams::seed)
      .def(
          "validate", [](const LinkParams& p, const std::string& where) { validate(p, where); },
          py::arg("where") = "link",
          "Raises ValueError 'WHERE: key: problem' for the first invalid parameter")
      .def("as_dict", &uvms::python::linkParamsDict,
           "{profile, rate_hz, bitrate_bps, latency_s, jitter_s, loss, burst, tdma, seed}: the keys of a "
           "`link:` section (config/README.md)")
      .def("__repr__", &paramsRepr);
  m.def("link_profile", &linkProfile, py::arg("name"),
        "The named link profile (ideal, tether, optical, acoustic, acoustic-slow); ValueError listing the "
        "names "
        "for an unknown one");
  m.def("link_profile_names", &linkProfileNames, "Names of the link profiles");
  m.def("link_paced_duration", &linkPacedDuration, py::arg("duration_s"), py::arg("stale_gain"),
        "The run length that gives a slow link the same share of the mission as the paper's link has in "
        "duration_s: the delayed exchange scales the common velocity by the stale gain, so the transport "
        "takes 1 / stale_gain times as long (README, \"Cooperation over a real link\"). Never shorter than "
        "duration_s, whole seconds, at most MAX_PACED_DURATION_S; ValueError for a stale gain outside "
        "(0, 1]");
  m.attr("MAX_PACED_DURATION_S") = kMaxPacedDuration;
  m.def(
      "apply_link_overrides",
      [](const LinkParams& p, double latency_s, double loss, double bitrate_bps, int64_t seed,
         const std::string& policy) {
        LinkOverrides o;
        o.latency_s = latency_s;
        o.loss = loss;
        o.bitrate_bps = bitrate_bps;
        o.seed = seed;
        return applyOverrides(p, o, parsePolicy(policy), "");
      },
      py::arg("params"), py::arg("latency_s") = -1.0, py::arg("loss") = -1.0, py::arg("bitrate_bps") = -1.0,
      py::arg("seed") = -1, py::arg("policy") = "weighted",
      "The profile with command-line overrides applied as every agent and uvms-linkd apply them "
      "(coop/link_setup.hpp: the burst kept valid, TDMA slots grown for a longer latency); negative: not "
      "overridden");
  m.def("air_time", &airTime, py::arg("params"), py::arg("bytes"), "Air time [s] of a message of `bytes`");

  py::class_<ExchangeSchedule>(
      m, "ExchangeSchedule",
      "When an agent starts a transmission on the common slot clock (slot k starts at "
      "k * cycle_s); link_model.hpp ExchangeSchedule")
      .def_readonly("cycle_s", &ExchangeSchedule::cycle_s)
      .def_readonly("period_s", &ExchangeSchedule::period_s)
      .def_readonly("tdma", &ExchangeSchedule::tdma)
      .def_readonly("index", &ExchangeSchedule::index)
      .def_readonly("count", &ExchangeSchedule::count)
      .def_readonly("period_cycles", &ExchangeSchedule::period_cycles)
      .def_readonly("phase", &ExchangeSchedule::phase)
      .def("due", &ExchangeSchedule::due, py::arg("slot"), "Does this agent start a transmission in `slot`?")
      .def("next_due", &ExchangeSchedule::nextDue, py::arg("slot"), "The first due slot >= `slot`")
      .def("slot_at", &ExchangeSchedule::slotAt, py::arg("t"), "The control slot that contains time t")
      .def("slot_start", &ExchangeSchedule::slotStart, py::arg("slot"))
      .def("window", &ExchangeSchedule::window, py::arg("slot"),
           "Transmission window of `slot` (TDMA slot, rate period or the slot): one transmission per window")
      .def("window_end", &ExchangeSchedule::windowEnd, py::arg("slot"),
           "End [s] of the window of `slot`: a TDMA message must have arrived by then");
  m.def("schedule_for", &scheduleFor, py::arg("params"), py::arg("index"), py::arg("count"),
        py::arg("cycle_s") = 0.01, "The exchange schedule of agent `index` (0-based) among `count` agents");

  py::class_<LinkModel>(m, "LinkModel",
                        "The link model of `num_agents` agents (deterministic under params.seed): transmit() "
                        "gives every receiver's arrival time or None (lost)")
      .def(py::init<const LinkParams&, int, double>(), py::arg("params"), py::arg("num_agents"),
           py::arg("cycle_s") = 0.01)
      .def(
          "transmit",
          [](LinkModel& m, int sender, int bytes, double t) {
            Delivery d;
            m.transmit(sender, bytes, t, d);
            py::list out;
            for (int k = 0; k < d.count; ++k) {
              const auto j = static_cast<std::size_t>(k);
              out.append(py::make_tuple(
                  d.receiver[j], d.lost[j] ? py::object(py::none()) : py::object(py::float_(d.arrival[j]))));
            }
            return out;
          },
          py::arg("sender"), py::arg("bytes"), py::arg("t"),
          "One transmission of `bytes` by agent `sender` (0-based) at t [s]: [(receiver, arrival time or "
          "None "
          "when lost)] for every other agent, [] when the model rejects it (see last_verdict and counters)")
      .def_property_readonly(
          "last_verdict", [](const LinkModel& m) { return std::string(toString(m.lastVerdict())); },
          "Outcome of the last transmit: sent, invalid, not_own_slot, not_due, already_sent, busy, "
          "slot_overrun")
      .def_property_readonly("counters", [](const LinkModel& m) { return modelCountersDict(m.counters()); })
      .def_property_readonly("params", &LinkModel::params)
      .def_property_readonly("num_agents", &LinkModel::numAgents)
      .def_property_readonly("cycle_s", &LinkModel::cycle)
      .def(
          "schedule",
          [](const LinkModel& m, int i) {
            if (i < 0 || i >= m.numAgents()) throw py::index_error("agent index out of range");
            return m.schedule(i);
          },
          py::arg("index"), "The exchange schedule of agent `index` (0-based)");
}

}  // namespace uvms::python
