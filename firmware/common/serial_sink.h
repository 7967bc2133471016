// A Link's byte sink over an Arduino HardwareSerial port (sketches only:
// the host tests use their own sink). room() is the free space in the
// transmit buffer, so a frame that does not fit is dropped, never waited for.
#ifndef ROBOMAGELLAN_SERIAL_SINK_H
#define ROBOMAGELLAN_SERIAL_SINK_H

#include <Arduino.h>

#include "link.h"

namespace rm {

class SerialSink : public Sink {
 public:
  explicit SerialSink(HardwareSerial& port) : port_(port) {}
  size_t room() const override { return size_t(port_.availableForWrite()); }
  void write(const uint8_t* data, size_t length) override { port_.write(data, length); }

 private:
  HardwareSerial& port_;
};

}  // namespace rm

#endif  // ROBOMAGELLAN_SERIAL_SINK_H
