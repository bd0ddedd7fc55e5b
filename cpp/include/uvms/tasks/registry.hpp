// Registry of task factories keyed by task type (mc_rtc style). The built-in catalogue
// (catalogue.hpp) is registered by registerBuiltinTasks(); users can add their own types.
#pragma once
#include <functional>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "uvms/tasks/config.hpp"
#include "uvms/tasks/task.hpp"

namespace uvms::tasks {

// A factory reads the task's own keys from cfg (name and type are already consumed) and must leave no
// key unread; the registry calls cfg.finish() after it.
using TaskFactory =
    std::function<std::unique_ptr<Task>(const std::string& name, ConfigMap& cfg, const UvmsModel& model)>;

class TaskRegistry {
 public:
  TaskRegistry() = default;
  // A registry holding every built-in task type.
  static TaskRegistry builtin();

  void add(const std::string& type, TaskFactory factory);  // throws std::invalid_argument if taken
  bool contains(const std::string& type) const;
  std::vector<std::string> types() const;

  // Builds a task from a map {name: ..., type: ..., <task keys>}; throws ConfigError naming the file,
  // the key and the problem (unknown type, unknown key, wrong type/size, inverted thresholds, ...).
  std::unique_ptr<Task> create(ConfigMap& cfg, const UvmsModel& model) const;

 private:
  std::map<std::string, TaskFactory> factories_;
};

void registerBuiltinTasks(TaskRegistry& registry);

}  // namespace uvms::tasks
