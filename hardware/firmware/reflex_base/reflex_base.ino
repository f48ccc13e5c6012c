// reflex-base: the thesis robot's Arduino UNO firmware (drive motor, steering motor with two
// limit switches and an infrared centre mark). Protocol and wiring: hardware/firmware/README.md.
//
// One command per line ('\n', '\r' ignored), 115200 baud, 8N1. Every command is answered at
// once with "OK <cmd> ..." or "ERR <cmd> <reason>"; steering moves that end later report
// "DONE ..." or "ERR ..." when they end. Any valid command feeds the watchdog: with no command
// for 500 ms both motors stop and "ERR W watchdog" is sent once.

#include <Arduino.h>

#define FIRMWARE_VERSION "1.0"

// ---- pins (README.md, wiring) --------------------------------------------------------------
const uint8_t PIN_DRIVE_PWM = 5;   // H-bridge A enable (timer 0 PWM, 980 Hz)
const uint8_t PIN_DRIVE_IN1 = 4;   // H-bridge A direction: IN1 high = forward
const uint8_t PIN_DRIVE_IN2 = 7;
const uint8_t PIN_STEER_EN = 6;    // H-bridge B enable (full on while the motor runs)
const uint8_t PIN_STEER_IN1 = 8;   // IN1 high = towards the left lock
const uint8_t PIN_STEER_IN2 = 9;
const uint8_t PIN_LIMIT_LEFT = 2;  // limit switches to ground, internal pull-ups: LOW = pressed
const uint8_t PIN_LIMIT_RIGHT = 3;
const uint8_t PIN_IR_CENTRE = A0;  // IR reflex sensor, LOW while the centre mark is in view
const uint8_t PIN_LED = 13;        // on while a motor runs

const unsigned long WATCHDOG_MS = 500;
const unsigned long HOMING_TIMEOUT_MS = 5000;
const uint8_t LINE_MAX = 32;

// ---- state ---------------------------------------------------------------------------------
enum SteerMode { STEER_IDLE, STEER_MOVING, STEER_HOMING };

int drivePwm = 0;          // -255 .. 255
int steerDir = 0;          // -1 right, 0 stopped, +1 left
SteerMode steerMode = STEER_IDLE;
int homingDir = 0;
int lastSide = 0;          // the side the steering was last moved to (+1 left, -1 right)
bool homed = false;
unsigned long homingStart = 0;
unsigned long lastCommand = 0;
bool watchdogTripped = false;
char lastError[24] = "none";

char line[LINE_MAX + 1];
uint8_t lineLen = 0;
bool lineOverflow = false;

// ---- motors --------------------------------------------------------------------------------
static bool leftPressed() { return digitalRead(PIN_LIMIT_LEFT) == LOW; }
static bool rightPressed() { return digitalRead(PIN_LIMIT_RIGHT) == LOW; }
static bool centreSeen() { return digitalRead(PIN_IR_CENTRE) == LOW; }

static void setDrive(int pwm) {
  drivePwm = constrain(pwm, -255, 255);
  digitalWrite(PIN_DRIVE_IN1, drivePwm > 0 ? HIGH : LOW);
  digitalWrite(PIN_DRIVE_IN2, drivePwm < 0 ? HIGH : LOW);
  analogWrite(PIN_DRIVE_PWM, abs(drivePwm));
}

static void setSteerMotor(int dir) {
  steerDir = dir;
  digitalWrite(PIN_STEER_IN1, dir > 0 ? HIGH : LOW);
  digitalWrite(PIN_STEER_IN2, dir < 0 ? HIGH : LOW);
  digitalWrite(PIN_STEER_EN, dir != 0 ? HIGH : LOW);
  if (dir != 0) {
    lastSide = dir;
    homed = false;
  }
}

static void stopAll() {
  setDrive(0);
  setSteerMotor(0);
  steerMode = STEER_IDLE;
}

static void setError(const char *e) {
  strncpy(lastError, e, sizeof(lastError) - 1);
  lastError[sizeof(lastError) - 1] = '\0';
}

// ---- replies -------------------------------------------------------------------------------
static void reply(const char *kind, char cmd, const char *text) {
  Serial.print(kind);
  Serial.print(' ');
  Serial.print(cmd);
  if (text && text[0]) {
    Serial.print(' ');
    Serial.print(text);
  }
  Serial.print('\n');
}

static void status() {
  Serial.print(F("STATUS left="));
  Serial.print(leftPressed() ? 1 : 0);
  Serial.print(F(" right="));
  Serial.print(rightPressed() ? 1 : 0);
  Serial.print(F(" centre="));
  Serial.print(centreSeen() ? 1 : 0);
  Serial.print(F(" homing="));
  Serial.print(steerMode == STEER_HOMING ? 1 : 0);
  Serial.print(F(" homed="));
  Serial.print(homed ? 1 : 0);
  Serial.print(F(" drive="));
  Serial.print(drivePwm);
  Serial.print(F(" steer="));
  Serial.print(steerDir);
  Serial.print(F(" err="));
  Serial.print(lastError);
  Serial.print('\n');
}

// ---- commands ------------------------------------------------------------------------------
// Parse a signed decimal integer filling the rest of the line; false if malformed.
static bool parseInt(const char *s, long *out) {
  while (*s == ' ') s++;
  if (!*s) return false;
  bool neg = false;
  if (*s == '-' || *s == '+') {
    neg = *s == '-';
    s++;
  }
  if (!*s) return false;
  long v = 0;
  while (*s >= '0' && *s <= '9') {
    v = v * 10 + (*s - '0');
    if (v > 100000) return false;
    s++;
  }
  while (*s == ' ') s++;
  if (*s) return false;
  *out = neg ? -v : v;
  return true;
}

static void startSteer(int dir) {
  if ((dir > 0 && leftPressed()) || (dir < 0 && rightPressed())) {
    setSteerMotor(0);
    steerMode = STEER_IDLE;
    reply("DONE", 'S', dir > 0 ? "L" : "R");
    return;
  }
  setSteerMotor(dir);
  steerMode = dir == 0 ? STEER_IDLE : STEER_MOVING;
}

static void startHoming() {
  if (centreSeen()) {
    setSteerMotor(0);
    steerMode = STEER_IDLE;
    homed = true;
    reply("DONE", 'H', "");
    return;
  }
  // no position feedback: turn back from the side last moved to (left first if unknown)
  if (leftPressed()) homingDir = -1;
  else if (rightPressed()) homingDir = 1;
  else homingDir = lastSide != 0 ? -lastSide : 1;
  setSteerMotor(homingDir);
  steerMode = STEER_HOMING;
  homingStart = millis();
}

static void handle(char *cmd) {
  char c = cmd[0];
  char *arg = cmd + 1;
  long v = 0;
  switch (c) {
    case 'V':
      if (*arg) { reply("ERR", c, "no argument expected"); return; }
      reply("OK", c, "reflex-base " FIRMWARE_VERSION);
      break;
    case 'P':  // ping: feeds the watchdog
      if (*arg) { reply("ERR", c, "no argument expected"); return; }
      reply("OK", c, "");
      break;
    case 'Q':
      if (*arg) { reply("ERR", c, "no argument expected"); return; }
      status();
      break;
    case 'X':
      if (*arg) { reply("ERR", c, "no argument expected"); return; }
      stopAll();
      reply("OK", c, "");
      break;
    case 'D':
      if (!parseInt(arg, &v) || v < -255 || v > 255) {
        reply("ERR", c, "expected an integer -255..255");
        return;
      }
      setDrive((int)v);
      {
        char buf[8];
        itoa((int)v, buf, 10);
        reply("OK", c, buf);
      }
      break;
    case 'S':
      if (!parseInt(arg, &v) || v < -1 || v > 1) {
        reply("ERR", c, "expected -1, 0 or 1");
        return;
      }
      {
        char buf[4];
        itoa((int)v, buf, 10);
        reply("OK", c, buf);
      }
      startSteer((int)v);
      break;
    case 'H':
      if (*arg) { reply("ERR", c, "no argument expected"); return; }
      reply("OK", c, "");
      startHoming();
      break;
    default:
      reply("ERR", '?', "unknown command");
      return;
  }
  lastCommand = millis();
  if (watchdogTripped) {
    watchdogTripped = false;
  }
}

static void readSerial() {
  while (Serial.available() > 0) {
    char ch = (char)Serial.read();
    if (ch == '\r') continue;
    if (ch == '\n') {
      line[lineLen] = '\0';
      if (lineOverflow) reply("ERR", '?', "line too long");
      else if (lineLen > 0) handle(line);
      lineLen = 0;
      lineOverflow = false;
      continue;
    }
    if (lineLen < LINE_MAX) line[lineLen++] = ch;
    else lineOverflow = true;
  }
}

// ---- the steering state machine ------------------------------------------------------------
static void updateSteering() {
  if (steerMode == STEER_MOVING) {
    if ((steerDir > 0 && leftPressed()) || (steerDir < 0 && rightPressed())) {
      int d = steerDir;
      setSteerMotor(0);
      steerMode = STEER_IDLE;
      reply("DONE", 'S', d > 0 ? "L" : "R");
    }
  } else if (steerMode == STEER_HOMING) {
    if (centreSeen()) {
      setSteerMotor(0);
      steerMode = STEER_IDLE;
      homed = true;
      reply("DONE", 'H', "");
    } else if ((steerDir > 0 && leftPressed()) || (steerDir < 0 && rightPressed())) {
      setSteerMotor(-steerDir);  // passed the mark unseen or started wrong: sweep back
    } else if (millis() - homingStart > HOMING_TIMEOUT_MS) {
      setSteerMotor(0);
      steerMode = STEER_IDLE;
      setError("homing timeout");
      reply("ERR", 'H', "timeout");
    }
  }
}

void setup() {
  pinMode(PIN_DRIVE_PWM, OUTPUT);
  pinMode(PIN_DRIVE_IN1, OUTPUT);
  pinMode(PIN_DRIVE_IN2, OUTPUT);
  pinMode(PIN_STEER_EN, OUTPUT);
  pinMode(PIN_STEER_IN1, OUTPUT);
  pinMode(PIN_STEER_IN2, OUTPUT);
  pinMode(PIN_LIMIT_LEFT, INPUT_PULLUP);
  pinMode(PIN_LIMIT_RIGHT, INPUT_PULLUP);
  pinMode(PIN_IR_CENTRE, INPUT_PULLUP);
  pinMode(PIN_LED, OUTPUT);
  stopAll();
  Serial.begin(115200);
  lastCommand = millis();
  Serial.print(F("READY reflex-base " FIRMWARE_VERSION "\n"));
}

void loop() {
  readSerial();
  updateSteering();
  if (!watchdogTripped && millis() - lastCommand > WATCHDOG_MS) {
    bool running = drivePwm != 0 || steerDir != 0;
    stopAll();
    watchdogTripped = true;
    if (running) {
      setError("watchdog");
      reply("ERR", 'W', "watchdog");
    }
  }
  digitalWrite(PIN_LED, (drivePwm != 0 || steerDir != 0) ? HIGH : LOW);
}
