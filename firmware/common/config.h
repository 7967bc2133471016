// Timing, limits and calibration shared by the two boards (and mirrored by
// the Python side in robomagellan/hardware/). One place to change them.
#ifndef ROBOMAGELLAN_CONFIG_H
#define ROBOMAGELLAN_CONFIG_H

#include <stdint.h>

namespace rm {

constexpr uint8_t kFirmwareMajor = 1;
constexpr uint8_t kFirmwareMinor = 0;

// Both links (Pi <-> sensor board over USB, sensor board <-> motor board
// over UART2) run at this rate.
constexpr uint32_t kBaudRate = 115200;

// --- Sensor board -----------------------------------------------------------

// The Pi sends a heartbeat (and its wheel setpoints) every 20 ms; after this
// long without one the motors are stopped. Short, so that a hung Pi stops the
// robot well within 100 ms; long enough for four missed heartbeats.
constexpr uint16_t kHeartbeatTimeoutMs = 80;
// Wheel setpoints older than this are not obeyed.
constexpr uint16_t kSetpointTimeoutMs = 80;
// No valid pulse from the RC receiver for this long: signal lost, stop.
// (RC frames come every 20 ms; the original firmware had no timeout at all.)
constexpr uint16_t kRcTimeoutMs = 80;
// Setpoints go to the motor board at this period (and at once on a stop).
constexpr uint16_t kForwardPeriodMs = 20;
// Status (heartbeat, RF, buttons, bumper, stop reason) at this period, and
// at once when something in it changes.
constexpr uint16_t kStatusPeriodMs = 100;
// Counters and firmware version.
constexpr uint16_t kCountersPeriodMs = 1000;
// The motor board counts as present while its heartbeat is younger than this.
constexpr uint16_t kMotorLinkTimeoutMs = 300;
// Buttons and bumper are sampled at this period and change state after
// kDebounceSamples equal samples in a row.
constexpr uint8_t kInputSamplePeriodMs = 5;
constexpr uint8_t kDebounceSamples = 4;

// RC receiver (pulse widths in microseconds). Channel 1 is the mode switch,
// channel 2 the trigger (throttle), channel 3 the steering, as on the
// original robot.
constexpr uint16_t kRcMinValidUs = 800;
constexpr uint16_t kRcMaxValidUs = 2200;
constexpr uint16_t kRcManualAboveUs = 1500;   // ch1 above: manual mode
constexpr uint16_t kRcTriggerHeldUs = 1800;   // ch2 at or above: dead-man held
constexpr uint16_t kRcNeutralUs = 1500;
constexpr uint16_t kRcDeadbandUs = 40;
constexpr uint16_t kRcSpanUs = 400;           // neutral to full deflection
// Wheel speed at full deflection in manual (transport) mode.
constexpr int32_t kManualMaxMrev = 2000;

// Sonars (HC-SR04 style: trigger pulse, echo pulse as long as the round
// trip). Fired in pairs, as on the original robot, one pair per slot.
constexpr uint32_t kSonarSlotUs = 30000;
constexpr uint32_t kSonarMaxEchoUs = 23500;   // about 4.0 m; longer is "no echo"
constexpr uint32_t kSonarSpeedOfSoundMmPerS = 343000;  // dry air at 20 C
constexpr int32_t kSonarMaxRangeMm = 4000;

// --- Motor board ------------------------------------------------------------

// The wheel speed controller runs at this period, from a hardware timer.
constexpr uint16_t kSpeedSamplePeriodMs = 20;
// No setpoint from the sensor board for this long: motors off.
constexpr uint16_t kMotorSetpointTimeoutMs = 100;
// Encoder counts per wheel revolution in x4 decoding (as measured on the
// original robot).
constexpr float kEncoderCountsPerRev = 1632.67f;
// Motor limit: setpoints beyond it are clamped and counted.
constexpr int32_t kMaxSetpointMrev = 5500;

}  // namespace rm

#endif  // ROBOMAGELLAN_CONFIG_H
