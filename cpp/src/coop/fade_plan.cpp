#include "uvms/coop/fade_plan.hpp"

#include "uvms/icat/bells.hpp"

namespace uvms::coop {
namespace {

// The factor of one decision at slot k (the value before its ramp: where the other goal left it).
double factorOf(const FadeDecision& d, int32_t k, const FadeTiming& t) noexcept {
  const double from = d.goal ? 0.0 : 1.0, to = d.goal ? 1.0 : 0.0;
  if (d.decided == FadeDecision::kNever) return to;
  const int64_t tau = int64_t(k) - (int64_t(d.decided) + t.lead);
  if (tau <= 0) return from;
  if (t.ramp <= 0 || tau >= t.ramp) return to;
  return icat::incBell(double(tau), 0.0, double(t.ramp), from, to);
}

}  // namespace

void FadeHistory::push(const FadeDecision& d) noexcept {
  previous_ = newest_;
  newest_ = d;
}

void FadeHistory::hear(int32_t slot, int age, bool clamped, bool goal) noexcept {
  // The same decision again, an older one, or one whose age the wire cut (settled: nothing new to learn).
  if (goal == newest_.goal && (clamped || int64_t(slot) - age <= newest_.decided)) return;
  push(FadeDecision{clamped ? FadeDecision::kNever : int32_t(int64_t(slot) - age), goal});
}

double FadeHistory::at(int32_t k, const FadeTiming& t) const noexcept {
  return factorOf(k >= newest_.decided ? newest_ : previous_, k, t);
}

bool FadeHistory::settled(int32_t k, const FadeTiming& t) const noexcept {
  return newest_.decided == FadeDecision::kNever || int64_t(k) >= int64_t(newest_.decided) + t.lead + t.ramp;
}

}  // namespace uvms::coop
