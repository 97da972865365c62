// terresoro.ino - the project's own firmware for TerreSoRo (protocol v1).
//
// One DC motor per limb spools its tendon (paper, Sec. "TerreSoRo": 450 ms per limb
// transition). Each motor sits on an H-bridge driven by a pin pair (IN1, IN2): curled =
// IN1 high (spool), relaxing = IN2 high for the unspool pulse, then both low (coast).
// The limb count N is fixed at compile time: -DTERRESORO_LIMBS=3 builds the three-limb
// robot's board (default 4, the paper's robot). States are 1..2^N, limb 1 the most
// significant bit; the hello reply says N when it is not four. The host speaks protocol
// v1 (docs/firmware-protocol.md):
//
//   host  -> board:  <id> <verb> [args...]*HH\n      HH = XOR of the bytes before '*'
//   board -> host:   ack/nack/st/cyc/done/stopped/hello lines, framed the same way
//
// Everything runs from loop() on millis(): no delay(), so a stop or a heartbeat loss takes
// effect at once, even mid-cycle. Input is read into a fixed buffer with a hard bound
// (lines over V1_MAX_LINE bytes are refused whole, nothing is written past the buffer).

#include <Arduino.h>

// ---- configuration ---------------------------------------------------------------------
#ifndef TERRESORO_LIMBS
#define TERRESORO_LIMBS 4
#endif
#if TERRESORO_LIMBS < 1 || TERRESORO_LIMBS > 6
#error "TERRESORO_LIMBS must be 1..6 (an Uno has six pin pairs on pins 2..13)"
#endif
#define NLIMBS TERRESORO_LIMBS
#define NSTATES (1 << NLIMBS)  // states 1..NSTATES
// H-bridge pins per limb, limb 1 first: {IN1 (spool), IN2 (unspool)}; limb k on pins
// 2k, 2k+1 (the four-limb wiring of the published robot: 2,3 4,5 6,7 8,9). The table
// holds the built limbs only, so the four-limb build is the same image as before.
static const uint8_t MOTOR_PINS[NLIMBS][2] = {
    {2, 3},
#if NLIMBS > 1
    {4, 5},
#endif
#if NLIMBS > 2
    {6, 7},
#endif
#if NLIMBS > 3
    {8, 9},
#endif
#if NLIMBS > 4
    {10, 11},
#endif
#if NLIMBS > 5
    {12, 13},
#endif
};
#define SERIAL_BAUD 9600
#define PROTOCOL_VERSION 1
#define NSLOTS 8        // gaits the board holds
#define MAX_STATES 20   // states per gait
#define V1_MAX_LINE 80  // bytes per line, checksum and line end included
#define MAX_WORDS (V1_MAX_LINE / 2)  // words in a line, at most
#define MAX_ID 2147483647UL

// ---- state -----------------------------------------------------------------------------
static uint8_t slots[NSLOTS][MAX_STATES];
static uint8_t slotLen[NSLOTS];
static uint16_t transitionMs = 450;
static uint16_t unspoolMs = 50;
static uint16_t heartbeatMs = 2000;

static uint8_t limbs = 0;  // limb bits of the current state (state number - 1)
static bool unspooling[NLIMBS];
static unsigned long unspoolStart[NLIMBS];

static bool running = false;
static uint32_t runId = 0;
static uint8_t runSlot = 0;
static uint16_t runCycles = 0;
static uint16_t runDone = 0;
static uint8_t runIndex = 0;
static uint16_t stateMs = 450;
static unsigned long stateStart = 0;

static bool armed = false;  // the heartbeat watchdog runs after the first valid command
static unsigned long lastRx = 0;

static char line[V1_MAX_LINE + 1];
static uint8_t lineLen = 0;
static bool overflow = false;

// ---- output ----------------------------------------------------------------------------
static char out[V1_MAX_LINE + 8];
static uint8_t outLen = 0;

static void outStr(const char *s) {
  while (*s && outLen < V1_MAX_LINE) out[outLen++] = *s++;
}

static void outU32(uint32_t v) {
  char tmp[11];
  uint8_t n = 0;
  do {
    tmp[n++] = '0' + (v % 10);
    v /= 10;
  } while (v && n < sizeof(tmp));
  if (outLen < V1_MAX_LINE) out[outLen++] = ' ';
  while (n && outLen < V1_MAX_LINE) out[outLen++] = tmp[--n];
}

static void outWord(const char *s) {
  if (outLen < V1_MAX_LINE) out[outLen++] = ' ';
  outStr(s);
}

static void send() {
  static const char HEX_DIGITS[] = "0123456789ABCDEF";
  uint8_t c = 0;
  for (uint8_t i = 0; i < outLen; i++) c ^= (uint8_t)out[i];
  out[outLen++] = '*';
  out[outLen++] = HEX_DIGITS[c >> 4];
  out[outLen++] = HEX_DIGITS[c & 15];
  out[outLen++] = '\n';
  Serial.write((const uint8_t *)out, outLen);
  outLen = 0;
}

static void begin(const char *verb, uint32_t id) {
  outLen = 0;
  outStr(verb);
  outU32(id);
}

static void ack(uint32_t id) {
  begin("ack", id);
  send();
}

static void nack(uint32_t id, const char *reason) {
  begin("nack", id);
  outWord(reason);
  send();
}

// ---- motors ----------------------------------------------------------------------------
static void drive(uint8_t limb, uint8_t in1, uint8_t in2) {
  digitalWrite(MOTOR_PINS[limb][0], in1);
  digitalWrite(MOTOR_PINS[limb][1], in2);
}

// Enter limb bits `bits` (limb 1 = bit N-1): curl by spooling, relax with an unspool pulse.
static void setLimbs(uint8_t bits, unsigned long now) {
  for (uint8_t limb = 0; limb < NLIMBS; limb++) {
    uint8_t mask = (1 << (NLIMBS - 1)) >> limb;
    bool curl = bits & mask;
    bool was = limbs & mask;
    if (curl) {
      unspooling[limb] = false;
      drive(limb, HIGH, LOW);
    } else if (was && unspoolMs > 0) {
      unspooling[limb] = true;
      unspoolStart[limb] = now;
      drive(limb, LOW, HIGH);
    } else if (!unspooling[limb]) {
      drive(limb, LOW, LOW);
    }
  }
  limbs = bits;
}

static void updateUnspool(unsigned long now) {
  for (uint8_t limb = 0; limb < NLIMBS; limb++) {
    if (unspooling[limb] && now - unspoolStart[limb] >= unspoolMs) {
      unspooling[limb] = false;
      drive(limb, LOW, LOW);
    }
  }
}

// Relax every limb at once and report why; a run in progress ends here.
static void relaxAll(const char *reason, unsigned long now) {
  bool wasRunning = running;
  running = false;
  setLimbs(0, now);
  begin("stopped", wasRunning ? runId : 0);
  outWord(reason);
  outU32(wasRunning ? runDone : 0);
  outU32(now);
  send();
}

static void beginState(unsigned long now) {
  uint8_t state = slots[runSlot][runIndex];
  stateStart = now;
  setLimbs(state - 1, now);
  begin("st", runId);
  outU32(runDone);
  outU32(state);
  outU32(now);
  send();
}

// ---- input -----------------------------------------------------------------------------
static int hexValue(char c) {
  if (c >= '0' && c <= '9') return c - '0';
  if (c >= 'A' && c <= 'F') return c - 'A' + 10;
  if (c >= 'a' && c <= 'f') return c - 'a' + 10;
  return -1;
}

// Parse a decimal number of at most 10 digits into *v; false when not a number or > max.
static bool parseU32(const char *s, uint32_t max, uint32_t *v) {
  uint32_t n = 0;
  uint8_t digits = 0;
  if (!*s) return false;
  for (; *s; s++) {
    if (*s < '0' || *s > '9' || ++digits > 10) return false;
    uint32_t d = *s - '0';
    if (n > (0xFFFFFFFFUL - d) / 10) return false;
    n = n * 10 + d;
  }
  if (n > max) return false;
  *v = n;
  return true;
}

static void handleLine(char *text, uint8_t len, unsigned long now) {
  while (len && text[len - 1] == '\r') len--;
  if (len == 0) return;
  text[len] = 0;
  // Checksum: exactly two hex digits after the last '*'.
  int star = -1;
  for (int i = len - 1; i >= 0; i--) {
    if (text[i] == '*') {
      star = i;
      break;
    }
  }
  if (star < 0 || len - star != 3) return nack(0, "checksum");
  int hi = hexValue(text[star + 1]), lo = hexValue(text[star + 2]);
  uint8_t c = 0;
  for (int i = 0; i < star; i++) c ^= (uint8_t)text[i];
  if (hi < 0 || lo < 0 || c != (uint8_t)(hi * 16 + lo)) return nack(0, "checksum");
  text[star] = 0;
  for (int i = 0; i < star; i++) {
    if (text[i] < 0x20 || text[i] > 0x7E) return nack(0, "syntax");
  }
  // Split into words at single spaces (an empty word is a syntax error).
  char *words[MAX_WORDS];
  uint8_t n = 0;
  char *p = text;
  words[n++] = p;
  for (; *p; p++) {
    if (*p == ' ') {
      *p = 0;
      if (n >= MAX_WORDS) return nack(0, "args");
      words[n++] = p + 1;
    }
  }
  uint32_t id;
  if (n < 2 || !parseU32(words[0], MAX_ID, &id)) return nack(0, "syntax");
  const char *verb = words[1];
  uint8_t nargs = n - 2;
  uint8_t lo_args, hi_args;
  // From here on the id is known: refusals carry it.
  if (!strcmp(verb, "hello") || !strcmp(verb, "hb") || !strcmp(verb, "stop")) {
    lo_args = 0, hi_args = 0;
  } else if (!strcmp(verb, "def")) {
    lo_args = 2, hi_args = 1 + MAX_STATES;
  } else if (!strcmp(verb, "run")) {
    lo_args = 2, hi_args = 3;
  } else if (!strcmp(verb, "cfg")) {
    lo_args = 3, hi_args = 3;
  } else {
    return nack(id, "verb");
  }
  uint32_t a[1 + MAX_STATES];
  for (uint8_t i = 0; i < nargs; i++) {
    uint32_t v;
    if (!parseU32(words[2 + i], 0xFFFFFFFFUL, &v)) return nack(id, "syntax");
    if (i < 1 + MAX_STATES) a[i] = v;  // more are refused below, never stored
  }
  if (nargs < lo_args || nargs > hi_args) return nack(id, "args");
  // Range checks, as in agents/actuator/protocol/v1.py.
  if (!strcmp(verb, "def")) {
    if (a[0] >= NSLOTS) return nack(id, "range");
    for (uint8_t i = 1; i < nargs; i++) {
      if (a[i] < 1 || a[i] > NSTATES) return nack(id, "range");
    }
  } else if (!strcmp(verb, "run")) {
    if (a[0] >= NSLOTS || a[1] > 65535) return nack(id, "range");
    if (nargs == 3 && (a[2] < 10 || a[2] > 60000)) return nack(id, "range");
  } else if (!strcmp(verb, "cfg")) {
    if (a[0] < 10 || a[0] > 60000 || a[1] > a[0] || a[2] < 100 || a[2] > 60000)
      return nack(id, "range");
  }
  // A valid command: it counts as a heartbeat.
  lastRx = now;
  armed = true;
  if (!strcmp(verb, "hb")) return ack(id);
  if (!strcmp(verb, "hello")) {
    begin("ack", id);
    outU32(PROTOCOL_VERSION);
    outU32(NSLOTS);
    outU32(MAX_STATES);
    // The limb count only when it is not four: a four-limb board's reply is protocol 1's.
    if (NLIMBS != 4) outU32(NLIMBS);
    return send();
  }
  if (!strcmp(verb, "stop")) {
    ack(id);
    return relaxAll("stop", now);
  }
  if (!strcmp(verb, "cfg")) {
    transitionMs = a[0];
    unspoolMs = a[1];
    heartbeatMs = a[2];
    return ack(id);
  }
  if (!strcmp(verb, "def")) {
    if (running && runSlot == a[0]) return nack(id, "busy");
    for (uint8_t i = 1; i < nargs; i++) slots[a[0]][i - 1] = a[i];
    slotLen[a[0]] = nargs - 1;
    return ack(id);
  }
  // run
  if (running) return nack(id, "busy");
  if (slotLen[a[0]] == 0) return nack(id, "slot");
  runId = id;
  runSlot = a[0];
  runCycles = a[1];
  stateMs = nargs == 3 ? a[2] : transitionMs;
  runDone = 0;
  runIndex = 0;
  ack(id);
  if (runCycles == 0) {
    begin("done", id);
    outU32(0);
    outU32(now);
    return send();
  }
  running = true;
  beginState(now);
}

static void readSerial(unsigned long now) {
  while (Serial.available() > 0) {
    int b = Serial.read();
    if (b < 0) return;
    if (b == '\n') {
      if (overflow) {
        nack(0, "toolong");
      } else {
        handleLine(line, lineLen, now);
      }
      lineLen = 0;
      overflow = false;
    } else if (lineLen < V1_MAX_LINE - 1) {
      line[lineLen++] = (char)b;
    } else {
      overflow = true;  // keep reading to the line end, store nothing more
    }
  }
}

// ---- main ------------------------------------------------------------------------------
void setup() {
  for (uint8_t limb = 0; limb < NLIMBS; limb++) {
    pinMode(MOTOR_PINS[limb][0], OUTPUT);
    pinMode(MOTOR_PINS[limb][1], OUTPUT);
    drive(limb, LOW, LOW);
  }
  Serial.begin(SERIAL_BAUD);
  begin("hello", 0);
  outLen = 0;
  outStr("hello terresoro");
  outU32(PROTOCOL_VERSION);
  outU32(millis());
  send();
}

void loop() {
  unsigned long now = millis();
  readSerial(now);
  now = millis();
  updateUnspool(now);
  if (armed && now - lastRx >= heartbeatMs) {
    armed = false;
    if (running || limbs != 0) relaxAll("heartbeat", now);
  }
  if (running && now - stateStart >= stateMs) {
    runIndex++;
    if (runIndex >= slotLen[runSlot]) {
      runIndex = 0;
      runDone++;
      begin("cyc", runId);
      outU32(runDone);
      outU32(now);
      send();
      if (runDone >= runCycles) {
        running = false;
        begin("done", runId);
        outU32(runDone);
        outU32(now);
        send();
        return;
      }
    }
    beginState(now);
  }
}
