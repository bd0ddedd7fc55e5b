// Fades announced ahead: the cooperation factor c of the delayed exchange over a slow link (agent.hpp).
//
// Over an acoustic link a packet is one of a few per second and one in five is lost, so a factor that
// travels as a sampled number (what the synchronous exchange sends, messages.hpp coop_scale_t) is known
// to a partner only at the instants it was heard: a 1-s fade sampled every 2 s reaches the partner as
// one value of the ramp, which it then holds for as long as the next packets are lost (measured: one
// agent at full speed for 8 s while its partner held 2 % of it, 0.8 m of object stretch). Each agent
// therefore sends the DECISION that starts its ramp, not the factor: the goal (cooperate or hold) and the
// slot at which it was decided. The ramp starts `lead` slots after the decision and lasts `ramp` slots
// (the bell of algorithm.md 3.5); before its start the factor stays where the previous ramp left it.
// With lead longer than the time a decision needs to reach the partners (a few transmission intervals,
// link_setup.hpp), every agent that heard a decision knows the factor it gives at every slot, and the
// team applies c(k) = min over the agents of their factors at slot k at the same time, in every agent.
// A decision is taken only when the previous ramp has finished, so each ramp runs from 0 to 1 or back.
//
// Everything here is noexcept and allocation-free.
#pragma once
#include <cstdint>
#include <limits>

namespace uvms::coop {

struct FadeDecision {
  static constexpr int32_t kNever = std::numeric_limits<int32_t>::min() / 2;  // before any slot
  int32_t decided = kNever;                                                   // slot of the decision
  bool goal = false;  // true: towards c = 1 (cooperate), false: towards c = 0 (hold the object)
};

// Timing of every agent's ramps (the same for the whole team).
struct FadeTiming {
  int32_t lead = 0;  // slots from a decision to the start of its ramp
  int32_t ramp = 0;  // slots of the ramp (0: a step)
};

// The newest two decisions of one agent (its own, or a partner's as heard).
class FadeHistory {
 public:
  // A decision as sent in a packet of slot `slot`: `age` slots before it, `clamped` if the wire's age
  // limit cut it (then only the goal is known, and it was reached long ago). A repeated decision is
  // recognised and ignored; a new goal, or the same goal at another slot (an unheard decision in between),
  // becomes the newest.
  void hear(int32_t slot, int age, bool clamped, bool goal) noexcept;
  // This agent's own decision at slot `slot`.
  void decide(int32_t slot, bool goal) noexcept { push(FadeDecision{slot, goal}); }
  const FadeDecision& newest() const noexcept { return newest_; }
  // The factor at slot k: from the newest decision taken at or before k, else from the previous one.
  double at(int32_t k, const FadeTiming& t) const noexcept;
  // Has the newest decision's ramp finished by slot k (a new decision may be taken)?
  bool settled(int32_t k, const FadeTiming& t) const noexcept;

 private:
  void push(const FadeDecision& d) noexcept;
  FadeDecision newest_{}, previous_{};
};

}  // namespace uvms::coop
