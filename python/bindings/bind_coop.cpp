// Python bindings of the coop component (uvms._core.coop): exchange codec and validation, coordination
// policies, the link model (bind_link.cpp), and the N-agent cooperative scenario runner of the sim
// component (sim/coop_scenario.hpp) with its per-agent records and metrics.
// Configuration errors (std::invalid_argument) arrive in Python as ValueError.
#include <pybind11/eigen.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include "errors.hpp"
#include "link_dict.hpp"
#include "uvms/coop/agent.hpp"
#include "uvms/coop/messages.hpp"
#include "uvms/coop/policy.hpp"
#include "uvms/sim/coop_scenario.hpp"

namespace py = pybind11;

namespace uvms::python {

void bindLink(py::module_& m);  // bind_link.cpp: the link model

namespace {

using namespace uvms::coop;
using sim::AgentMetrics;
using sim::AgentRecords;
using sim::CoopScenario;
using sim::loadScenario;
using sim::ScenarioConfig;
using sim::ScenarioMetrics;
using sim::ScenarioOptions;

Matrix cols(const Matrix& M, int n) {
  return M.leftCols(n).transpose();
}

py::dict countersDict(const ExchangeCounters& c) {
  py::dict d;
  d["accepted"] = c.accepted;
  d["own_echo"] = c.own_echo;
  d["unknown_channel"] = c.unknown_channel;
  d["truncated"] = c.truncated;
  d["malformed"] = c.malformed;
  d["foreign_agent"] = c.foreign_agent;
  d["duplicate"] = c.duplicate;
  d["out_of_order"] = c.out_of_order;
  d["non_finite"] = c.non_finite;
  d["invalid_value"] = c.invalid_value;
  d["out_of_bounds"] = c.out_of_bounds;
  d["bad_tag"] = c.bad_tag;
  d["replayed"] = c.replayed;
  d["rejected"] = c.rejected();
  d["held"] = c.held;
  d["missing"] = c.missing;
  d["scale_held"] = c.scale_held;
  d["extrapolated"] = c.extrapolated;
  d["scale_missing"] = c.scale_missing;
  d["positions_accepted"] = c.positions_accepted;
  return d;
}

py::dict linkDict(const LinkCounters& c) {
  py::dict d;
  d["sent"] = c.sent;
  d["send_failed"] = c.send_failed;
  d["received"] = c.received;
  d["dropped_overflow"] = c.dropped_overflow;
  d["dropped_busy"] = c.dropped_busy;
  d["dropped_schedule"] = c.dropped_schedule;
  d["dropped_oversize"] = c.dropped_oversize;
  d["lost"] = c.lost;
  d["bytes_sent"] = c.bytes_sent;
  return d;
}

Proposal makeProposal(int id, int seq, const Vector6& xdot, double mu, const Matrix6& H) {
  Proposal p;
  p.agent_id = id;
  p.seq = seq;
  p.xdot = xdot;
  p.mu = mu;
  p.H = H;
  return p;
}

py::dict metricsDict(const CoopScenario& s) {
  const ScenarioMetrics& m = s.metrics();
  py::dict d;
  d["max_object_twist_mismatch"] = m.max_object_twist_mismatch;
  d["max_estimate_drift_m"] = m.max_estimate_drift_m;
  d["max_estimate_drift_rad"] = m.max_estimate_drift_rad;
  d["final_estimate_disagreement_m"] = m.final_estimate_disagreement_m;
  d["max_estimate_disagreement_m"] = m.max_estimate_drift_m;
  d["final_estimate_disagreement_rad"] = m.final_estimate_disagreement_rad;
  d["max_object_stretch_m"] = m.max_object_stretch_m;
  d["agreement_delay_cycles"] = s.agreementDelay();
  d["exchange_timeout_s"] = s.exchangeTimeout();
  d["min_vehicle_distance_m"] = m.min_vehicle_distance_m;
  d["vvd_min_distance_m"] = m.vvd_min_distance_m;
  d["max_tilt_after_2s_rad"] = m.max_tilt_after_2s_rad;
  d["min_joint_margin_rad"] = m.min_joint_margin_rad;
  d["max_ydot_step"] = m.max_ydot_step;
  d["max_xc_step"] = m.max_xc_step;
  d["max_halves_mismatch"] = m.max_halves_mismatch;
  d["min_scale"] = m.min_scale;
  d["failed_cycles"] = m.failed_cycles;
  d["bytes_per_exchange_message"] = s.bytesPerExchangeMessage();
  d["bytes_per_scale_message"] = scaleEncodedSize();
  d["exchange_messages_logged"] = s.exchangeMessagesLogged();
  d["bytes_per_position_message"] = positionEncodedSize();
  return d;
}

// The per-agent figures (coop_scenario.hpp AgentMetrics); NaN where a figure is undefined.
py::dict agentMetricsDict(const CoopScenario& s, int i) {
  const AgentMetrics& m = s.metrics().agent[static_cast<std::size_t>(i)];
  const control::Controller& c = s.agent(i).controller();
  py::dict d;
  d["id"] = m.id;
  d["final_position_error_m"] = m.final_position_error_m;
  d["final_orientation_error_rad"] = m.final_orientation_error_rad;
  d["time_to_1cm_s"] = m.time_to_1cm_s;
  d["mean_speed_mps"] = m.mean_speed_mps;
  d["mean_ref_speed_mps"] = m.mean_ref_speed_mps;
  d["speed_ratio"] = m.speed_ratio;
  d["min_joint_margin_rad"] = m.min_joint_margin_rad;
  d["max_tilt_rad"] = m.max_tilt_rad;
  d["max_safety_row_violation"] = m.max_safety_row_violation;
  d["time_in_hold_s"] = m.time_in_hold_s;
  d["bytes_sent"] = m.bytes_sent;
  d["true_final_position_error_m"] = m.true_final_position_error_m;
  d["true_final_orientation_error_rad"] = m.true_final_orientation_error_rad;
  py::dict v;
  v["task"] = m.violation_task >= 0 ? c.task(m.violation_task).name() : std::string();
  v["row"] = m.violation_row;
  v["t"] = m.violation_t;
  d["violation"] = v;
  py::dict act;
  for (const auto& [name, a] : m.final_safety_activations) act[py::str(name)] = Vector(a);
  d["final_safety_activations"] = act;
  return d;
}

py::dict recordsDict(const CoopScenario& s, int i) {
  const AgentRecords& r = s.records(i);
  const int n = s.stepsDone();
  py::dict d;
  d["id"] = r.id;
  d["steps"] = n;
  d["t"] = Vector(s.time().head(n));
  d["q"] = cols(r.q, n);
  d["qdot"] = cols(r.qdot, n);
  d["vehicle_position"] = cols(r.vehicle_position, n);
  d["vehicle_velocity"] = cols(r.vehicle_velocity, n);
  d["object_position"] = cols(r.object_position, n);
  d["position_error"] = cols(r.position_error, n);
  d["orientation_error"] = cols(r.orientation_error, n);
  d["xstar"] = cols(r.xstar, n);
  d["xc"] = cols(r.xc, n);
  d["realised_twist"] = cols(r.realised, n);
  d["mu"] = Vector(r.mu.head(n));
  d["scale"] = Vector(r.scale.head(n));
  d["tilt"] = Vector(r.tilt.head(n));
  d["partners_fresh"] = Eigen::VectorXi(r.partners_fresh.head(n));
  d["status"] = Eigen::VectorXi(r.status.head(n));
  d["partner_positions"] = Eigen::VectorXi(r.partner_positions.head(n));
  d["mode"] = Eigen::VectorXi(r.mode.head(n));
  d["fade"] = Vector(r.fade.head(n));
  d["true_object_position"] = cols(r.true_object_position, n);
  const CoopAgent& a = s.agent(i);
  d["exchange"] = countersDict(a.exchange().counters());
  d["link"] = linkDict(s.link(i).counters());
  d["q_min"] = Vector(a.model().arm(0).q_min);
  d["q_max"] = Vector(a.model().arm(0).q_max);
  return d;
}

}  // namespace

void bindCoop(py::module_& m) {
  bindLink(m);
  m.def(
      "encoded_size", [](const std::string& policy) { return encodedSize(parsePolicy(policy)); },
      py::arg("policy"),
      "Encoded LCM size in bytes of one exchange message of the policy (mean 62, weighted 70, projected "
      "238)");
  m.def("scale_encoded_size", &scaleEncodedSize, "Encoded size in bytes of the scale-factor message (22)");
  m.def("position_encoded_size", &positionEncodedSize,
        "Encoded size in bytes of the vehicle-position message coop_position_t (46)");
  m.attr("LAWS") = py::make_tuple(lawName(Law::Paper), lawName(Law::Constrained));

  py::class_<Exchange>(m, "Exchange",
                       "One agent's exchange endpoint: encodes own messages, validates received ones")
      .def(py::init([](const std::string& object, int self_id, const std::vector<int>& partners,
                       const std::string& policy) {
             ExchangeConfig c;
             c.object = object;
             c.self_id = self_id;
             c.partners = partners;
             c.policy = parsePolicy(policy);
             return std::make_unique<Exchange>(c);
           }),
           py::arg("object"), py::arg("self_id"), py::arg("partners"), py::arg("policy") = "weighted")
      .def_property_readonly("twist_channel", &Exchange::twistChannel)
      .def_property_readonly("scale_channel", &Exchange::scaleChannel)
      .def_property_readonly("position_channel", &Exchange::positionChannel)
      .def(
          "pack_position",
          [](Exchange& e, int seq, double t, const Vector3& p) {
            const Status s = e.packPosition(seq, t, p);
            if (!ok(s)) throw std::invalid_argument(std::string("pack_position: ") + toString(s));
            return py::bytes(reinterpret_cast<const char*>(e.positionBytes()),
                             static_cast<std::size_t>(e.positionSize()));
          },
          py::arg("seq"), py::arg("t"), py::arg("position"))
      .def(
          "pack_proposal",
          [](Exchange& e, int seq, const Vector6& xdot, double mu, const Matrix6& H) {
            const Status s = e.packProposal(makeProposal(e.config().self_id, seq, xdot, mu, H));
            if (!ok(s)) throw std::invalid_argument(std::string("pack_proposal: ") + toString(s));
            return py::bytes(reinterpret_cast<const char*>(e.proposalBytes()),
                             static_cast<std::size_t>(e.proposalSize()));
          },
          py::arg("seq"), py::arg("xdot"), py::arg("mu") = 1.0, py::arg("H") = Matrix6::Identity())
      .def(
          "pack_scale",
          [](Exchange& e, int seq, double scale) {
            const Status s = e.packScale(seq, scale);
            if (!ok(s)) throw std::invalid_argument(std::string("pack_scale: ") + toString(s));
            return py::bytes(reinterpret_cast<const char*>(e.scaleBytes()),
                             static_cast<std::size_t>(e.scaleSize()));
          },
          py::arg("seq"), py::arg("scale"))
      .def(
          "receive",
          [](Exchange& e, const std::string& channel, const py::bytes& data) {
            const std::string b = data;
            return std::string(verdictName(e.receive(
                channel.c_str(), reinterpret_cast<const uint8_t*>(b.data()), static_cast<int>(b.size()))));
          },
          py::arg("channel"), py::arg("data"),
          "Validate one message; returns the verdict ('accepted', 'truncated', ...)")
      .def(
          "gather",
          [](Exchange& e, int seq, const Vector6& own_xdot, double own_mu) {
            Proposal out[kMaxAgents];
            int self = -1;
            const int n =
                e.gather(seq, makeProposal(e.config().self_id, seq, own_xdot, own_mu, Matrix6::Identity()),
                         out, &self);
            py::list l;
            for (int i = 0; i < n; ++i) {
              py::dict d;
              d["agent_id"] = out[i].agent_id;
              d["seq"] = out[i].seq;
              d["xdot"] = Vector6(out[i].xdot);
              d["mu"] = out[i].mu;
              d["H"] = Matrix6(out[i].H);
              l.append(d);
            }
            return l;
          },
          py::arg("seq"), py::arg("own_xdot"), py::arg("own_mu") = 1.0)
      .def_property_readonly("counters", [](const Exchange& e) { return countersDict(e.counters()); });

  m.def(
      "combine",
      [](const std::string& policy, const std::vector<Vector6>& xdot, const std::vector<double>& mu,
         const std::vector<Matrix6>& H, int self, double mu0) {
        PolicyParams p;
        p.kind = parsePolicy(policy);
        p.mu0 = mu0;
        const int n = static_cast<int>(xdot.size());
        if (n < 2 || n > kMaxAgents) throw std::invalid_argument("combine: 2..8 proposals");
        if (!mu.empty() && static_cast<int>(mu.size()) != n) throw std::invalid_argument("combine: mu size");
        if (!H.empty() && static_cast<int>(H.size()) != n) throw std::invalid_argument("combine: H size");
        Coordinator c(p, n);
        std::vector<Proposal> props;
        for (int i = 0; i < n; ++i)
          props.push_back(makeProposal(i, 0, xdot[static_cast<std::size_t>(i)],
                                       mu.empty() ? 1.0 : mu[static_cast<std::size_t>(i)],
                                       H.empty() ? Matrix6::Identity() : H[static_cast<std::size_t>(i)]));
        Vector6 xc;
        const Status s = c.combine(props.data(), n, self, xc);
        if (!ok(s)) throw std::invalid_argument(std::string("combine: ") + toString(s));
        return py::make_tuple(xc, Matrix(c.halves()));
      },
      py::arg("policy"), py::arg("xdot"), py::arg("mu") = std::vector<double>{},
      py::arg("H") = std::vector<Matrix6>{}, py::arg("self") = 0, py::arg("mu0") = 1e-3,
      "Common velocity of n proposals in agent order; returns (own half, 6 x n halves)");
  m.def(
      "admissible_subspace",
      [](const Matrix6& Qs, double lambda, double eta) {
        Matrix6 H;
        const Status s = admissibleSubspace(Qs, {lambda, eta}, H);
        if (!ok(s)) throw std::invalid_argument(std::string("admissible_subspace: ") + toString(s));
        return H;
      },
      py::arg("Qs"), py::arg("lambda_") = 1e-4, py::arg("eta") = 1e-2);

  py::class_<CoopScenario>(m, "Scenario",
                           "N-agent cooperative transport run (synchronous cycle, LCM-encoded exchange)")
      .def(py::init([](const std::string& path, std::optional<int> agents, std::optional<std::string> policy,
                       std::optional<std::string> law, std::optional<double> dt,
                       std::optional<double> duration, const std::optional<Eigen::Matrix4d>& goal,
                       std::optional<std::string> log_path, std::optional<std::string> link_profile,
                       std::optional<double> link_latency_s, std::optional<double> link_loss,
                       std::optional<double> link_bitrate_bps, std::optional<int64_t> link_seed,
                       bool link_paced) {
             ScenarioConfig cfg = loadScenario(path);
             ScenarioOptions o;  // its -1 / "" mean "the scenario file's"; None here
             o.agents = agents.value_or(-1);
             o.policy = policy.value_or("");
             o.law = law.value_or("");
             o.dt = dt.value_or(-1.0);
             o.duration = duration.value_or(-1.0);
             o.log_path = log_path.value_or("");
             o.link_profile = link_profile.value_or("");
             o.link_latency_s = link_latency_s.value_or(-1.0);
             o.link_loss = link_loss.value_or(-1.0);
             o.link_bitrate_bps = link_bitrate_bps.value_or(-1.0);
             o.link_seed = link_seed.value_or(-1);
             o.link_paced = link_paced;
             if (goal) {
               o.has_goal = true;
               o.goal.matrix() = *goal;
             }
             return std::make_unique<CoopScenario>(cfg, o);
           }),
           py::arg("path"), py::arg("agents") = std::nullopt, py::arg("policy") = std::nullopt,
           py::arg("law") = std::nullopt, py::arg("dt") = std::nullopt, py::arg("duration") = std::nullopt,
           py::arg("goal") = std::nullopt, py::arg("log_path") = std::nullopt,
           py::arg("link_profile") = std::nullopt, py::arg("link_latency_s") = std::nullopt,
           py::arg("link_loss") = std::nullopt, py::arg("link_bitrate_bps") = std::nullopt,
           py::arg("link_seed") = std::nullopt, py::arg("link_paced") = false,
           "Load a scenario YAML; None (the default) takes a value from the file, log_path None writes no "
           "log; link_profile a named link-model profile and link_* single numbers overriding it; "
           "link_paced: the duration divided by the link's stale gain (link_paced_duration)")
      .def(
          "link_description",
          [](const CoopScenario& s) {
            const ScenarioConfig& c = s.config();
            py::dict d;
            d["type"] = c.link;
            if (c.link != "memq") {
              for (auto item : linkParamsDict(c.link_model)) d[item.first] = item.second;
            } else {
              d["profile"] = "memq";
            }
            d["exchange"] = s.agreementDelay() > 0 ? "delayed" : "synchronous";
            d["agreement_delay_cycles"] = s.agreementDelay();
            d["exchange_timeout_s"] = s.exchangeTimeout();
            d["max_packet_bytes"] = s.maxPacketBytes();
            d["stale_gain"] = s.staleGain();
            return d;
          },
          "the effective link (profile and every number) and the exchange timing it gives")
      .def(
          "step", [](CoopScenario& s) { raiseIfFailed(s.step(), "step"); },
          "one synchronous cycle of every agent; a failed agent cycle raises ControlError")
      .def(
          "run",
          [](CoopScenario& s, std::optional<int> max_steps) {
            py::gil_scoped_release release;
            return s.run(max_steps.value_or(-1));
          },
          py::arg("max_steps") = std::nullopt,
          "up to max_steps cycles (all remaining if None); returns the cycles run")
      .def("finish_log", &CoopScenario::finishLog)
      .def_property_readonly("done", &CoopScenario::done)
      .def_property_readonly("steps_done", &CoopScenario::stepsDone)
      .def_property_readonly("total_steps", &CoopScenario::totalSteps)
      .def_property_readonly("dt", &CoopScenario::dt)
      .def_property_readonly("num_agents", &CoopScenario::numAgents)
      .def_property_readonly("agent_ids",
                             [](const CoopScenario& s) {
                               std::vector<int> ids;
                               for (int i = 0; i < s.numAgents(); ++i) ids.push_back(s.agent(i).id());
                               return ids;
                             })
      .def_property_readonly(
          "policy", [](const CoopScenario& s) { return std::string(policyName(s.config().policy.kind)); })
      .def_property_readonly("law",
                             [](const CoopScenario& s) { return std::string(lawName(s.config().law)); })
      .def_property_readonly("goal", [](const CoopScenario& s) { return Eigen::Matrix4d(s.goal().matrix()); })
      .def_property_readonly("object_start",
                             [](const CoopScenario& s) { return Eigen::Matrix4d(s.objectStart().matrix()); })
      .def_property_readonly("tilt_bound", &CoopScenario::tiltBound)
      .def_property_readonly("goal_tolerance_m",
                             [](const CoopScenario& s) { return s.config().goal_tolerance_m; })
      .def_property_readonly("goal_tolerance_rad",
                             [](const CoopScenario& s) { return s.config().goal_tolerance_rad; })
      .def_property_readonly("metrics", &metricsDict)
      .def("records", &recordsDict, py::arg("index"), "Per-cycle records of agent `index` (0-based)")
      .def("agent_metrics", &agentMetricsDict, py::arg("index"),
           "Per-agent figures of agent `index` (0-based) as of the last step (coop_scenario.hpp "
           "AgentMetrics)")
      .def(
          "state",
          [](const CoopScenario& s, int i) {
            if (i < 0 || i >= s.numAgents()) throw py::index_error("agent index out of range");
            const UvmsState& st = s.state(i);
            py::dict d;
            d["q"] = Vector(st.q);
            d["wTv"] = Eigen::Matrix4d(st.wTv.matrix());
            return d;
          },
          py::arg("index"),
          "State {q, wTv} of agent `index` (0-based); before the first step its start: the arm at q0 holding "
          "the object at object_start with the agent's grasp (the HIL fleet starts its vehicles there)");
}

}  // namespace uvms::python
