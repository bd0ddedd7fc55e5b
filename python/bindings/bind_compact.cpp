// Python bindings of the compact exchange encoding for slow links (uvms._core.coop, next to the LCM
// codec of bind_coop.cpp): packet sizes, the per-slot bytes and air time of both encodings
// (daemon/link_budget.hpp), and the codec and tag for the cross-language tests (tests/python).
#include <pybind11/eigen.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <optional>

#include "uvms/coop/compact.hpp"
#include "uvms/coop/compact_auth.hpp"
#include "uvms/daemon/link_budget.hpp"

namespace py = pybind11;

namespace uvms::python {

namespace {

using namespace uvms::coop;

CompactLayout layoutWithTag(int tag_bytes) {
  CompactLayout l;
  l.tag_bytes = tag_bytes;
  validateLayout(l, "compact");
  return l;
}

}  // namespace

void bindCompact(py::module_& m) {
  m.def(
      "compact_header",
      [](py::bytes data, std::int32_t expected) {
        const std::string b = data;
        const auto* p = reinterpret_cast<const std::uint8_t*>(b.data());
        const int n = static_cast<int>(b.size());
        const int wire = compactWireSlot(p, n);
        return py::make_tuple(compactSender(p, n),
                              wire < 0 ? -1 : unwrapSlot(std::uint16_t(wire), expected < 0 ? 0 : expected));
      },
      py::arg("data"), py::arg("expected_slot"),
      "(agent id, slot) that a compact packet's header claims, its 16-bit slot unwrapped to the slot "
      "nearest expected_slot as a receiver does (compact.hpp unwrapSlot); (-1, -1) for a packet too short "
      "or of another version; not authenticated (the receiver's tag check is)");
  m.def(
      "compact_size",
      [](const std::string& policy, bool proposal, bool position, bool estimate, int tag_bytes) {
        return compactSize(layoutWithTag(tag_bytes), parsePolicy(policy), proposal, position, estimate);
      },
      py::arg("policy"), py::arg("proposal") = true, py::arg("position") = false, py::arg("estimate") = false,
      py::arg("tag_bytes") = kCompactDefaultTagBytes,
      "Bytes of one compact exchange packet (default layout, uvms/coop/compact.hpp) with the given blocks "
      "and tag length");
  m.def(
      "lcm_exchange_size",
      [](const std::string& policy, int tag_bytes) {
        const int n = daemon::lcmExchangeBytes(parsePolicy(policy), tag_bytes);
        if (n < 0) throw std::invalid_argument("lcm_exchange_size: tag_bytes out of range");
        return n;
      },
      py::arg("policy"), py::arg("tag_bytes") = 16,
      "Bytes per slot of the LCM exchange: the policy's proposal and the scale message, each with the "
      "authentication trailer (README \"Security model\")");
  m.def(
      "exchange_link_budget",
      [](int compact_tag_bytes, int lcm_tag_bytes) {
        py::list rows;
        for (const daemon::LinkBudgetRow& r :
             daemon::linkBudget(layoutWithTag(compact_tag_bytes), lcm_tag_bytes)) {
          py::dict d, air;
          d["encoding"] = r.encoding;
          d["policy"] = policyName(r.policy);
          d["tag_bytes"] = r.tag_bytes;
          d["bytes"] = r.bytes;
          for (std::size_t i = 0; i < r.air_s.size(); ++i)
            air[py::int_(int(daemon::kModemBitRates[i]))] = r.air_s[i];
          d["air_s"] = air;
          rows.append(d);
        }
        return rows;
      },
      py::arg("compact_tag_bytes") = kCompactDefaultTagBytes, py::arg("lcm_tag_bytes") = 16,
      "Bytes and air time [s] per slot at 64, 460 and 5400 bit/s of each encoding (lcm, compact) and policy");
  m.def(
      "compact_encode",
      [](const std::string& policy, int agent_id, int seq, int slot, const std::optional<Vector6>& xdot,
         double mu, double scale, const std::optional<Matrix6>& H, const std::optional<Vector3>& position,
         const std::optional<Vector3>& estimate_position, const std::optional<Vector3>& estimate_rotation,
         int tag_bytes) {
        CompactPacket p;
        p.agent_id = agent_id;
        p.seq = std::uint8_t(seq & 0xff);
        p.slot = slot;
        p.has_proposal = xdot.has_value();
        if (xdot) p.xdot = *xdot;
        p.mu = mu;
        p.scale = scale;
        if (H) p.H = *H;
        p.has_position = position.has_value();
        if (position) p.position = *position;
        p.has_estimate = estimate_position.has_value();
        if (estimate_position) p.estimate_position = *estimate_position;
        if (estimate_rotation) p.estimate_rotation = *estimate_rotation;
        std::uint8_t buf[kCompactMaxBytes];
        const int n = encodeCompact(layoutWithTag(tag_bytes), parsePolicy(policy), p, buf, kCompactMaxBytes);
        if (n < 0) throw std::invalid_argument("compact_encode: agent id, slot or a number out of range");
        return py::bytes(reinterpret_cast<const char*>(buf), std::size_t(n));
      },
      py::arg("policy"), py::arg("agent_id"), py::arg("seq"), py::arg("slot"), py::arg("xdot") = py::none(),
      py::arg("mu") = 1.0, py::arg("scale") = 1.0, py::arg("H") = py::none(),
      py::arg("position") = py::none(), py::arg("estimate_position") = py::none(),
      py::arg("estimate_rotation") = py::none(), py::arg("tag_bytes") = kCompactDefaultTagBytes,
      "One compact packet (default layout) with a zero tag; xdot None: no proposal block");
  m.def(
      "compact_sign",
      [](const py::bytes& key, int sender, const std::string& channel, const py::bytes& packet, int slot,
         int tag_bytes) {
        const std::string k = key, pkt = packet;
        CompactAuth a({{std::uint32_t(sender), crypto::KeyBytes(k.begin(), k.end())}}, sender, tag_bytes);
        const int ch = a.addChannel(channel);
        std::string out = pkt;
        if (!a.sign(ch, slot, reinterpret_cast<std::uint8_t*>(out.data()), int(out.size())))
          throw std::invalid_argument("compact_sign: not a compact packet of that slot");
        return py::bytes(out);
      },
      py::arg("key"), py::arg("sender"), py::arg("channel"), py::arg("packet"), py::arg("slot"),
      py::arg("tag_bytes") = kCompactDefaultTagBytes,
      "The packet with its last tag_bytes replaced by the sender's tag (uvms/coop/compact_auth.hpp)");
}

}  // namespace uvms::python
