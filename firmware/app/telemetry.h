// Sends the binary stream's messages (docs/protocol.md) over the UART.
#pragma once
#include <stdint.h>

#include "core/frame.h"
#include "core/status.h"
#include "drivers/ak8963.h"
#include "drivers/mpu9250.h"

namespace fx {

// The STATUS and CONFIG bodies (docs/protocol.md) field by field: the AVR lays a struct out
// without padding and little-endian, as the wire is, so each goes out as its bytes (one
// copy instead of a writer call per field).
struct StatusReport {
  uint16_t flags;
  uint32_t dropped;
  uint16_t twi_errors;
  uint16_t recoveries;
  uint16_t reconfigs;
  uint16_t cpu_permille;
  uint8_t fault;
  uint16_t stack_free;
};
static_assert(sizeof(StatusReport) == 17, "STATUS body: 17 bytes, no padding");

struct ConfigReport {
  uint8_t fw_major;
  uint8_t fw_minor;
  uint8_t board_id;
  uint8_t whoami;
  uint16_t rate_hz;
  uint8_t smplrt_div;  // the MPU-9250 configuration's register codes
  uint8_t dlpf_cfg;
  uint8_t gyro_fs;
  uint8_t accel_fs;
  uint8_t ak_cntl1;
  uint8_t asa[3];
};
static_assert(sizeof(ConfigReport) == 14, "CONFIG body: 14 bytes, no padding");

class Telemetry {
 public:
  void raw(uint32_t t_us, const Mpu9250Sample& s, const Ak8963Sample& m, uint8_t mag_flags);
  void attitude(uint32_t t_us, const int32_t q_q30[4], const int32_t ypr_deg_q16[3],
                uint8_t flags);
  // Text mode: one Serial Plotter line per sample, attitude and/or raw counts.
  void text_sample(const int32_t* ypr_deg_q16, const Mpu9250Sample* s, const Ak8963Sample& m);
  void status(uint32_t t_us, const StatusReport& r);
  // Fills r's firmware version and board.
  void config(uint32_t t_us, ConfigReport& r);
  void text(uint32_t t_us, const uint8_t* s, uint8_t n);
  void reply(uint32_t t_us, bool ok, const uint8_t* s, uint8_t n);

  // Text mode: Arduino Serial Plotter lines instead of frames (docs/protocol.md).
  void set_text_mode(bool on) { text_mode_ = on; }
  bool text_mode() const { return text_mode_; }

  // Frames that found the transmit buffer full. They still took a sequence number, so the
  // host sees each one as a gap.
  uint16_t tx_dropped() const { return tx_dropped_; }

 private:
  FrameBuilder& begin(MsgId id, uint32_t t_us);
  void send();
  void line(class Text& t);

  FrameBuilder fb_;
  // The firmware's one Telemetry is in static storage (app.h): these start at zero, which
  // initializers would only write again at start-up.
  uint16_t seq_;
  uint16_t tx_dropped_;
  bool text_mode_;
};

}  // namespace fx
