// Links between cooperating agents. A link carries only encoded LCM messages (channel name + bytes),
// never shared state, so the same agent code runs in one process, in several processes and on
// several vehicles:
//   * LcmBus / LcmLink: a real LCM instance (memq:// in one process, file:// for deterministic logs
//     across processes, udpm:// on a network). Several agents of one process share one LcmBus, each
//     with its own LcmLink endpoint (its own receive queue of byte strings).
//   * ModelMedium / ModelLink: the simulated tether, optical or acoustic channel of LinkModel
//     (link_model.hpp): air time at a finite bit rate, latency and jitter, seeded losses (independent
//     or in bursts), TDMA slots, half-duplex modems; the same seed gives the same run on every machine.
// Receiving is non-blocking: receive(t, sink) hands every message that has arrived by time t to the
// sink (normally the agent's Exchange, which validates it). Time is an argument, never the wall clock.
//
// Allocation: the endpoints' queues are preallocated; LcmLink::send/receive call into liblcm, whose
// providers allocate per message (memq copies every published message into a heap node, udpm/file
// allocate receive buffers), so LCM link I/O is outside the allocation-free part of the cycle. The
// model link does not allocate after construction.
#pragma once
#include <array>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "uvms/coop/link_model.hpp"
#include "uvms/coop/messages.hpp"
#include "uvms/core/status.hpp"

struct _lcm_t;

namespace uvms::coop {

// Receives validated-or-not byte strings from a link.
class MessageSink {
 public:
  virtual ~MessageSink() = default;
  virtual void onMessage(const char* channel, const uint8_t* data, int size) noexcept = 0;
};

// Adapter: a sink that feeds an Exchange and remembers nothing else.
class ExchangeSink final : public MessageSink {
 public:
  explicit ExchangeSink(Exchange& ex) : ex_(ex) {}
  void onMessage(const char* channel, const uint8_t* data, int size) noexcept override {
    ex_.receive(channel, data, size);
  }

 private:
  Exchange& ex_;
};

struct LinkCounters {
  uint64_t sent = 0, send_failed = 0;
  uint64_t received = 0;
  uint64_t dropped_overflow = 0;  // receive queue full
  uint64_t dropped_busy = 0;      // model: sent while the modem was still transmitting (half duplex)
  uint64_t dropped_schedule = 0;  // model: outside the sender's schedule (TDMA slot, rate, slot overrun)
  uint64_t dropped_oversize = 0;  // message larger than kMaxMessageBytes
  uint64_t lost = 0;              // model: copies of sent messages lost on the way to a receiver
  uint64_t bytes_sent = 0;
};

class Link {
 public:
  virtual ~Link() = default;
  // Queue one message for all other endpoints at time t [s].
  virtual Status send(const char* channel, const uint8_t* data, int size, double t) noexcept = 0;
  // Deliver every message that has arrived by time t to sink; returns how many.
  virtual int receive(double t, MessageSink& sink) noexcept = 0;
  const LinkCounters& counters() const noexcept { return counters_; }

 protected:
  LinkCounters counters_;
};

// Fixed-capacity pool of (channel, bytes, delivery time) records; no allocation after construction.
// pop() hands out the due record (deliverAt <= t) with the earliest delivery time, ties in push order.
class ByteQueue {
 public:
  explicit ByteQueue(int capacity = 256);
  // False (nothing stored) if the pool is full, the channel name is longer than 63 characters or the
  // message is larger than kMaxMessageBytes.
  bool push(const char* channel, const uint8_t* data, int size, double deliverAt = 0.0) noexcept;
  bool pop(double t, MessageSink& sink) noexcept;
  int size() const noexcept { return count_; }
  int capacity() const noexcept { return static_cast<int>(records_.size()); }

 private:
  struct Record {
    std::array<char, 64> channel{};
    std::array<uint8_t, kMaxMessageBytes> data{};
    int size = 0;
    double deliverAt = 0.0;
    uint64_t order = 0;
    bool used = false;
  };
  std::vector<Record> records_;
  int count_ = 0;
  uint64_t next_ = 0;
};

class LcmLink;

// One LCM instance (lcm_create(url)) shared by the endpoints of this process. Throws
// std::runtime_error naming the URL if LCM cannot be created (e.g. udpm without a multicast route).
class LcmBus {
 public:
  explicit LcmBus(const std::string& url, const std::string& subscribePattern = Exchange::channelPattern());
  ~LcmBus();
  LcmBus(const LcmBus&) = delete;
  LcmBus& operator=(const LcmBus&) = delete;

  const std::string& url() const noexcept { return url_; }
  // Dispatch every message LCM has ready (non-blocking) into the endpoints' queues.
  int pump() noexcept;
  Status publish(const char* channel, const uint8_t* data, int size) noexcept;

 private:
  friend class LcmLink;
  static void onLcm(const void* rbuf, const char* channel, void* user) noexcept;
  void attach(LcmLink* l);
  void detach(LcmLink* l) noexcept;

  std::string url_;
  _lcm_t* lcm_ = nullptr;
  void* sub_ = nullptr;
  std::vector<LcmLink*> endpoints_;
  uint64_t dispatched_ = 0;
};

// An endpoint of an LcmBus. Every message on the bus (including the endpoint's own, as with a real
// LCM network) lands in its queue; the Exchange recognises and ignores its own echoes.
class LcmLink final : public Link {
 public:
  explicit LcmLink(LcmBus& bus, int queueCapacity = 256);
  ~LcmLink() override;
  Status send(const char* channel, const uint8_t* data, int size, double t) noexcept override;
  int receive(double t, MessageSink& sink) noexcept override;

 private:
  friend class LcmBus;
  void deliver(const char* channel, const uint8_t* data, int size) noexcept;
  LcmBus& bus_;
  ByteQueue queue_;
};

class ModelLink;

// A broadcast medium on one LinkModel (link_model.hpp): the simulated tether, optical or acoustic
// channel of `numAgents` agents, ModelLink i being agent index i of the model (its TDMA slot, its
// phase). Throws std::invalid_argument for invalid parameters (validate, scheduleFor).
class ModelMedium {
 public:
  ModelMedium(const LinkParams& p, int numAgents, double cycle_s = 0.01, int queueCapacity = 1024);
  ModelMedium(const ModelMedium&) = delete;
  ModelMedium& operator=(const ModelMedium&) = delete;
  const LinkModel& model() const noexcept { return model_; }

 private:
  friend class ModelLink;
  LinkModel model_;
  int queueCapacity_;
  std::vector<ModelLink*> endpoints_;  // by agent index; nullptr: not attached
  Delivery delivery_;                  // scratch of send()
};

// Agent `index`'s endpoint of a ModelMedium. A transmission the model rejects (see link_model.hpp)
// returns Status::Rejected and is counted in dropped_busy (half duplex) or dropped_schedule (the
// discipline); a sender does not hear itself.
class ModelLink final : public Link {
 public:
  // Throws std::invalid_argument for an index out of range or already attached.
  ModelLink(ModelMedium& medium, int index);
  ~ModelLink() override;
  Status send(const char* channel, const uint8_t* data, int size, double t) noexcept override;
  int receive(double t, MessageSink& sink) noexcept override;
  int index() const noexcept { return index_; }
  const ExchangeSchedule& schedule() const noexcept { return medium_.model_.schedule(index_); }
  TxVerdict lastVerdict() const noexcept { return last_; }

 private:
  ModelMedium& medium_;
  int index_;
  ByteQueue inbox_;
  TxVerdict last_ = TxVerdict::Sent;
};

}  // namespace uvms::coop
