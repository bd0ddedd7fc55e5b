// control::Controller (see controller.hpp).
#include "uvms/control/controller.hpp"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <map>
#include <set>

#include "uvms/icat/actions.hpp"
#include "uvms/icat/hierarchy.hpp"
#include "uvms/model/lie.hpp"

namespace uvms::control {

using tasks::ConfigError;
using tasks::ConfigMap;

struct Controller::Impl {
  std::string file;
  UvmsModel model;
  std::unique_ptr<UvmsData> data;
  UvmsState start;
  Isometry goal = Isometry::Identity();

  std::vector<std::unique_ptr<tasks::Task>> tasks;
  std::vector<tasks::TaskOutput> outs;
  std::vector<int> level_of, row_offset;
  std::vector<std::string> level_names;
  std::vector<int> always_active;  // levels whose a_T is 1 whatever the action (physical constraints)

  std::unique_ptr<icat::HierarchyModel> hm;
  std::unique_ptr<icat::HierarchyData> hd;
  std::unique_ptr<icat::ActionModel> am;
  std::unique_ptr<icat::ActionState> as;
  int initial_action = 0;
  PhaseSwitchRule rule;
  int object_task = -1;

  tasks::TaskContext ctx;
  Vector ydot;
  Status last = Status::NotConfigured;
  bool started = false;
  double last_t = 0.0;

  void zeroOutput() noexcept {
    ydot.setZero();
    hd->ydot.setZero();
  }
};

namespace {

std::string resolve(const std::string& base_file, const std::string& rel) {
  namespace fs = std::filesystem;
  fs::path p(rel);
  if (p.is_absolute()) return p.string();
  return (fs::path(base_file).parent_path() / p).lexically_normal().string();
}

bool finitePose(const Isometry& T) noexcept {
  return T.matrix().allFinite();
}

}  // namespace

Controller::Controller(const std::string& mission_file)
    : Controller(mission_file, tasks::TaskRegistry::builtin()) {}

Controller::Controller(const std::string& mission_file, const tasks::TaskRegistry& registry)
    : impl_(std::make_unique<Impl>()) {
  Impl& I = *impl_;
  I.file = mission_file;
  ConfigMap root(tasks::loadYamlFile(mission_file), mission_file, "");

  // ---- vehicle ----
  const std::string vehicle = resolve(mission_file, root.requireString("vehicle"));
  try {
    I.model = UvmsModel::fromYamlFile(vehicle);
  } catch (const std::exception& e) {
    root.fail("vehicle", std::string("cannot load the vehicle description: ") + e.what());
  }
  I.data = std::make_unique<UvmsData>(I.model);
  const int dof = I.model.dof();

  // ---- start and goal ----
  I.start = UvmsState(I.model);
  if (root.has("start")) {
    ConfigMap s = root.child("start");
    if (s.has("q")) I.start.q = s.getVector("q", I.model.nq(), I.start.q);
    if (s.has("pose")) I.start.wTv = s.getPose("pose", I.start.wTv);
    s.finish();
  }
  {
    const Vector qmin = I.model.qMin(), qmax = I.model.qMax();
    for (int i = 0; i < I.model.nq(); ++i)
      if (!(I.start.q(i) > qmin(i) && I.start.q(i) < qmax(i)))
        root.fail("start", "joint " + std::to_string(i) + " start position " + std::to_string(I.start.q(i)) +
                               " is outside its limits [" + std::to_string(qmin(i)) + ", " +
                               std::to_string(qmax(i)) + "]");
  }
  I.goal = root.getPose("goal", Isometry::Identity());
  I.ctx.wTg = I.goal;

  // ---- tasks ----
  std::map<std::string, int> task_index;
  {
    std::vector<ConfigMap> list = root.childList("tasks");
    if (list.empty()) root.fail("tasks", "must not be empty");
    for (ConfigMap& c : list) {
      std::unique_ptr<tasks::Task> t = registry.create(c, I.model);
      if (!task_index.emplace(t->name(), static_cast<int>(I.tasks.size())).second)
        c.fail("name", "duplicate task name '" + t->name() + "'");
      I.outs.push_back(t->makeOutput());
      I.tasks.push_back(std::move(t));
    }
  }
  I.level_of.assign(I.tasks.size(), -1);
  I.row_offset.assign(I.tasks.size(), 0);

  // ---- solver and levels ----
  icat::HierarchySpec spec;
  spec.dof = dof;
  if (root.has("solver")) {
    ConfigMap s = root.child("solver");
    spec.w = s.getDouble("weight", spec.w);
    s.checkNonNegative("weight", spec.w);
    if (s.has("damping")) {
      ConfigMap d = s.child("damping");
      spec.damping.lambda = d.getDouble("lambda", spec.damping.lambda);
      spec.damping.eta = d.getDouble("eta", spec.damping.eta);
      d.checkNonNegative("lambda", spec.damping.lambda);
      d.checkNonNegative("eta", spec.damping.eta);
      d.finish();
    }
    spec.dampingLevel = s.getBool("damping_level", spec.dampingLevel);
    s.finish();
  }
  {
    std::vector<ConfigMap> levels = root.childList("levels");
    if (levels.empty()) root.fail("levels", "must not be empty");
    std::set<std::string> names;
    for (std::size_t k = 0; k < levels.size(); ++k) {
      ConfigMap& c = levels[k];
      icat::LevelSpec ls;
      ls.name = c.requireString("name");
      if (ls.name.empty()) c.fail("name", "must not be empty");
      if (!names.insert(ls.name).second) c.fail("name", "duplicate level name '" + ls.name + "'");
      const std::vector<std::string> tl = c.requireStringList("tasks");
      if (tl.empty()) c.fail("tasks", "a level needs at least one task");
      for (const std::string& tn : tl) {
        auto it = task_index.find(tn);
        if (it == task_index.end()) c.fail("tasks", "unknown task '" + tn + "'");
        const int ti = it->second;
        if (I.level_of[static_cast<std::size_t>(ti)] >= 0)
          c.fail("tasks",
                 "task '" + tn + "' is already in level '" +
                     I.level_names[static_cast<std::size_t>(I.level_of[static_cast<std::size_t>(ti)])] + "'");
        I.level_of[static_cast<std::size_t>(ti)] = static_cast<int>(k);
        I.row_offset[static_cast<std::size_t>(ti)] = ls.rows;
        ls.rows += I.tasks[static_cast<std::size_t>(ti)]->rows();
      }
      if (c.getBool("always_active", false)) I.always_active.push_back(static_cast<int>(k));
      ls.reg.lambda = c.getDouble("lambda", ls.reg.lambda);
      ls.reg.eta = c.getDouble("eta", ls.reg.eta);
      c.checkNonNegative("lambda", ls.reg.lambda);
      c.checkNonNegative("eta", ls.reg.eta);
      c.finish();
      I.level_names.push_back(ls.name);
      spec.levels.push_back(ls);
    }
    for (std::size_t i = 0; i < I.tasks.size(); ++i)
      if (I.level_of[i] < 0) root.fail("levels", "task '" + I.tasks[i]->name() + "' is not in any level");
  }
  try {
    I.hm = std::make_unique<icat::HierarchyModel>(spec);
  } catch (const std::invalid_argument& e) {
    root.fail("levels", e.what());
  }
  I.hd = std::make_unique<icat::HierarchyData>(*I.hm);

  // ---- actions ----
  {
    ConfigMap a = root.child("actions");
    const double T = a.getDouble("transition_time", 1.0);
    if (!(T > 0.0) || !std::isfinite(T)) a.fail("transition_time", "must be finite and > 0");
    std::vector<icat::ActionSpec> specs;
    std::vector<ConfigMap> list = a.childList("list");
    if (list.empty()) a.fail("list", "needs at least one action");
    std::set<std::string> anames;
    for (ConfigMap& c : list) {
      icat::ActionSpec s;
      s.name = c.requireString("name");
      if (s.name.empty()) c.fail("name", "must not be empty");
      if (!anames.insert(s.name).second) c.fail("name", "duplicate action name '" + s.name + "'");
      s.levels = c.requireStringList("levels");
      std::set<std::string> seen;
      for (const std::string& l : s.levels) {
        if (I.hm->levelIndex(l) < 0) c.fail("levels", "unknown level '" + l + "'");
        if (!seen.insert(l).second) c.fail("levels", "level '" + l + "' listed twice");
      }
      c.finish();
      specs.push_back(s);
    }
    const std::string initial = a.getString("initial", specs.front().name);
    try {
      I.am = std::make_unique<icat::ActionModel>(*I.hm, specs, T);
    } catch (const std::invalid_argument& e) {
      a.fail("list", e.what());
    }
    I.initial_action = I.am->actionIndex(initial);
    if (I.initial_action < 0) a.fail("initial", "unknown action '" + initial + "'");
    a.finish();
    I.as = std::make_unique<icat::ActionState>(*I.am);
  }

  // ---- object task and phase switch ----
  for (std::size_t i = 0; i < I.tasks.size(); ++i)
    if (I.tasks[i]->type() == "object_pose") {
      I.object_task = static_cast<int>(i);
      break;
    }
  if (root.has("phase_switch")) {
    ConfigMap p = root.child("phase_switch");
    PhaseSwitchRule& r = I.rule;
    r.enabled = p.getBool("enabled", true);
    const std::string from = p.requireString("from");
    const std::string to = p.requireString("to");
    r.from_action = I.am->actionIndex(from);
    r.to_action = I.am->actionIndex(to);
    if (r.from_action < 0) p.fail("from", "unknown action '" + from + "'");
    if (r.to_action < 0) p.fail("to", "unknown action '" + to + "'");
    if (r.from_action == r.to_action) p.fail("to", "must differ from 'from'");
    const std::string tn = p.getString(
        "task", I.object_task >= 0 ? I.tasks[static_cast<std::size_t>(I.object_task)]->name() : "");
    auto it = task_index.find(tn);
    if (it == task_index.end()) p.fail("task", "unknown task '" + tn + "'");
    if (I.tasks[static_cast<std::size_t>(it->second)]->type() != "object_pose")
      p.fail("task", "task '" + tn + "' is not an object_pose task");
    r.task = it->second;
    r.position_error_below = p.getDouble("position_error_below", r.position_error_below);
    p.checkPositive("position_error_below", r.position_error_below);
    p.finish();
  }
  root.finish();

  I.ydot.setZero(dof);
  I.hd->transition.setZero();
  I.hd->ydot.setZero();
}

Controller::~Controller() = default;
Controller::Controller(Controller&&) noexcept = default;
Controller& Controller::operator=(Controller&&) noexcept = default;

const std::string& Controller::missionFile() const noexcept {
  return impl_->file;
}
const UvmsModel& Controller::model() const noexcept {
  return impl_->model;
}
const UvmsData& Controller::data() const noexcept {
  return *impl_->data;
}
int Controller::dof() const noexcept {
  return impl_->model.dof();
}
const UvmsState& Controller::startState() const noexcept {
  return impl_->start;
}
const Isometry& Controller::defaultGoal() const noexcept {
  return impl_->goal;
}

tasks::TaskContext& Controller::context() noexcept {
  return impl_->ctx;
}
const tasks::TaskContext& Controller::context() const noexcept {
  return impl_->ctx;
}
void Controller::setGoal(const Isometry& wTg) noexcept {
  impl_->ctx.wTg = wTg;
}

Status Controller::setPartnerPositions(const Vector3* positions, int count) noexcept {
  return setPartnerPositions(positions, nullptr, count);
}

Status Controller::setPartnerPositions(const Vector3* positions, const bool* missing, int count) noexcept {
  if (count < 0 || count > tasks::kMaxPartners || (count > 0 && positions == nullptr))
    return Status::InvalidArgument;
  for (int i = 0; i < count; ++i)
    if (!(missing != nullptr && missing[i]) && !positions[i].allFinite()) return Status::NonFiniteInput;
  for (int i = 0; i < tasks::kMaxPartners; ++i) {
    const auto k = static_cast<std::size_t>(i);
    const bool gone = i >= count || (missing != nullptr && missing[i]);
    impl_->ctx.partner_missing[k] = gone;
    if (!gone) impl_->ctx.partner_position[k] = positions[i];
  }
  impl_->ctx.num_partners = count;
  return Status::Ok;
}

int Controller::partnerSlots() const noexcept {
  int slots = 0;
  for (int i = 0; i < numTasks(); ++i) {
    const int s = task(i).partnerSlots();
    if (s > 0 && (slots == 0 || s < slots)) slots = s;
  }
  return slots;
}

Status Controller::prepare(double t, const UvmsState& state) noexcept {
  Impl& I = *impl_;
  auto failWith = [&](Status s) noexcept {
    I.zeroOutput();
    I.last = s;
    return s;
  };
  if (!std::isfinite(t)) return failWith(Status::NonFiniteInput);
  if (state.q.size() != I.model.nq()) return failWith(Status::SizeMismatch);
  if (!state.q.allFinite() || !finitePose(state.wTv)) return failWith(Status::NonFiniteInput);
  if (!finitePose(I.ctx.wTg)) return failWith(Status::NonFiniteInput);

  Status s = updateKinematics(I.model, state, *I.data);
  if (!ok(s)) return failWith(s);
  I.ctx.t = t;

  for (std::size_t i = 0; i < I.tasks.size(); ++i) {
    s = I.tasks[i]->update(I.model, *I.data, I.ctx, I.outs[i]);
    if (!ok(s)) return failWith(s);
    icat::LevelInput& L = I.hd->level[static_cast<std::size_t>(I.level_of[i])];
    const int off = I.row_offset[i];
    const int rows = I.tasks[i]->rows();
    // Column by column (contiguous runs of `rows`): Eigen's generic block assignment of a middle-rows
    // block costs several times the copy itself at these sizes.
    const tasks::TaskOutput& o = I.outs[i];
    for (Eigen::Index c = 0; c < L.J.cols(); ++c)
      std::copy_n(o.J.col(c).data(), rows, L.J.col(c).data() + off);
    std::copy_n(o.activation.data(), rows, L.a.data() + off);
    std::copy_n(o.reference.data(), rows, L.xref.data() + off);
  }

  if (!I.started) {
    s = I.as->setAction(*I.am, I.initial_action, t, true);  // ramp in from the empty action
    if (!ok(s)) return failWith(s);
    I.started = true;
  }
  const PhaseSwitchRule& r = I.rule;
  if (r.enabled && I.as->current() == r.from_action) {
    const double ep = I.outs[static_cast<std::size_t>(r.task)].error.head<3>().norm();
    if (ep < r.position_error_below) {
      s = I.as->setAction(*I.am, r.to_action, t, true);
      if (!ok(s)) return failWith(s);
    }
  }
  s = I.as->evaluate(*I.am, t, I.hd->transition);
  if (!ok(s)) return failWith(s);
  for (int k : I.always_active) I.hd->transition(k) = 1.0;
  I.last_t = t;
  I.last = Status::Ok;
  return Status::Ok;
}

Status Controller::solve() noexcept {
  Impl& I = *impl_;
  if (!ok(I.last)) {
    I.zeroOutput();
    return I.last;
  }
  const Status s = icat::solve(*I.hm, *I.hd);
  if (!ok(s) || !I.hd->ydot.allFinite()) {
    I.zeroOutput();
    I.last = ok(s) ? Status::NonFiniteInput : s;
    return I.last;
  }
  I.ydot = I.hd->ydot;
  return Status::Ok;
}

Status Controller::update(double t, const UvmsState& state) noexcept {
  const Status s = prepare(t, state);
  if (!ok(s)) return s;
  return solve();
}

Status Controller::update(double t, const UvmsState& state, VectorRef ydot) noexcept {
  if (ydot.size() != dof()) {
    impl_->zeroOutput();
    return Status::SizeMismatch;
  }
  const Status s = update(t, state);
  ydot = impl_->ydot;
  return s;
}

const Vector& Controller::ydot() const noexcept {
  return impl_->ydot;
}
Status Controller::lastStatus() const noexcept {
  return impl_->last;
}

int Controller::numTasks() const noexcept {
  return static_cast<int>(impl_->tasks.size());
}
const tasks::Task& Controller::task(int i) const noexcept {
  return *impl_->tasks[static_cast<std::size_t>(i)];
}
tasks::Task& Controller::task(int i) noexcept {
  return *impl_->tasks[static_cast<std::size_t>(i)];
}
const tasks::TaskOutput& Controller::taskOutput(int i) const noexcept {
  return impl_->outs[static_cast<std::size_t>(i)];
}
int Controller::taskLevel(int i) const noexcept {
  return impl_->level_of[static_cast<std::size_t>(i)];
}
int Controller::taskRowOffset(int i) const noexcept {
  return impl_->row_offset[static_cast<std::size_t>(i)];
}
int Controller::taskIndex(const std::string& name) const noexcept {
  for (std::size_t i = 0; i < impl_->tasks.size(); ++i)
    if (impl_->tasks[i]->name() == name) return static_cast<int>(i);
  return -1;
}

int Controller::numLevels() const noexcept {
  return static_cast<int>(impl_->level_names.size());
}
const std::string& Controller::levelName(int k) const noexcept {
  return impl_->level_names[static_cast<std::size_t>(k)];
}
const icat::HierarchyModel& Controller::hierarchyModel() const noexcept {
  return *impl_->hm;
}
const icat::HierarchyData& Controller::hierarchyData() const noexcept {
  return *impl_->hd;
}
icat::HierarchyData& Controller::hierarchyData() noexcept {
  return *impl_->hd;
}
int Controller::objectTaskIndex() const noexcept {
  return impl_->object_task;
}

int Controller::numActions() const noexcept {
  return impl_->am->numActions();
}
const std::string& Controller::actionName(int a) const noexcept {
  return impl_->am->name(a);
}
int Controller::actionIndex(const std::string& name) const noexcept {
  return impl_->am->actionIndex(name);
}
int Controller::currentAction() const noexcept {
  return impl_->as->current();
}
double Controller::lastSwitchTime() const noexcept {
  return impl_->as->switchTime();
}
double Controller::transitionTime() const noexcept {
  return impl_->am->transitionTime();
}
bool Controller::inTransition() const noexcept {
  return impl_->started && impl_->as->inTransition(*impl_->am, impl_->last_t);
}
const Vector& Controller::levelTransition() const noexcept {
  return impl_->hd->transition;
}
Status Controller::setAction(int action, double t, bool transition) noexcept {
  Impl& I = *impl_;
  const Status s = I.as->setAction(*I.am, action, t, transition);
  if (ok(s)) I.started = true;
  return s;
}
const PhaseSwitchRule& Controller::phaseSwitch() const noexcept {
  return impl_->rule;
}
const icat::ActionModel& Controller::actionModel() const noexcept {
  return *impl_->am;
}
const icat::ActionState& Controller::actionState() const noexcept {
  return *impl_->as;
}

void Controller::reset() noexcept {
  Impl& I = *impl_;
  *I.as = icat::ActionState(*I.am);
  I.started = false;
  I.last = Status::NotConfigured;
  I.last_t = 0.0;
  for (auto& t : I.tasks) t->reset();
  I.zeroOutput();
  I.hd->transition.setZero();
}

}  // namespace uvms::control
