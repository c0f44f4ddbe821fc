/* FRANK reference firmware: the device side of docs/protocol.md, portable C99.
 *
 * Freestanding: <stdint.h>, <stddef.h> and memcpy/memset from <string.h>; no heap, no
 * floating point arithmetic (IDENT's f64 scales are only copied), fixed buffers. Everything
 * hardware-specific goes through frank_hal; docs/firmware.md is the porting guide.
 *
 * Call pattern on a board:
 *   frank_init(&dev, &hal, &cfg)             once at boot (RESET latched, zero current)
 *   frank_tick(&dev, 1)                      from the tick_rate_hz timer interrupt
 *   frank_rx(&dev, bytes, n)                 from the main loop with whatever arrived
 *   frank_poll(&dev)                         optional, from anywhere: the watchdog check alone
 * frank_tick holds the safety work (watchdog, sampling, fault latching, current output), so it
 * keeps running when the communication code hangs or the link is gone (pass link_up = 0 to
 * skip only the TELEMETRY frame). frank_rx and frank_tick must not preempt each other: run
 * the receive path with the tick interrupt masked, or both in one context.
 */
#ifndef FRANK_H
#define FRANK_H

#include <stddef.h>
#include <stdint.h>

#define FRANK_PROTO_MAJOR 1
#define FRANK_PROTO_MINOR 1

/* docs/protocol.md §2 "Limits" */
#define FRANK_MAX_BODY 255u
#define FRANK_MAX_ENCODED 257u /* 255 + 255/254 + 1 */
#define FRANK_TX_MAX (FRANK_MAX_ENCODED + 2u)

/* Predicted setpoints a COMMAND may carry (protocol 1.1 command horizon, docs/protocol.md
 * §5a): (255 - 3 - 8 - 2) / 4. The device announces its own limit in IDENT
 * (frank_config.horizon_max <= FRANK_HORIZON_CAP; RAM is 4 bytes per entry). */
#define FRANK_HORIZON_CAP 60u
/* Ticks of TELEMETRY seqs kept to align a late COMMAND (more than any horizon). */
#define FRANK_SEQ_RING 64u

enum frank_msg_type {
    FRANK_HELLO = 0x01,
    FRANK_ARM = 0x02,
    FRANK_DISARM = 0x03,
    FRANK_CLEAR_FAULT = 0x04,
    FRANK_COMMAND = 0x10,
    FRANK_IDENT = 0x81,
    FRANK_ACK = 0x82,
    FRANK_TELEMETRY = 0x90
};

enum frank_fault {
    FRANK_F_WATCHDOG = 1u << 0,
    FRANK_F_OVERCURRENT = 1u << 1,
    FRANK_F_ENCODER = 1u << 2,
    FRANK_F_RESET = 1u << 3,
    FRANK_F_ESTOP = 1u << 4,
    FRANK_F_UNDERVOLTAGE = 1u << 5,
    FRANK_F_OVERTEMP = 1u << 6,
    FRANK_F_INTERNAL = 1u << 15
};

enum frank_ack_status { FRANK_ACK_OK = 0, FRANK_ACK_REFUSED_FAULT = 1, FRANK_ACK_REFUSED_NO_SESSION = 2,
                        FRANK_ACK_UNSUPPORTED = 3 };

/* One sensor sample, already in wire units (counts, mA). faults: fault conditions active right
 * now (e.g. FRANK_F_ESTOP while the button is pressed); the core latches them. All int32 so a
 * port can fill it from any language (the POSIX port's ctypes mirror is an int32 array). */
typedef struct {
    int32_t L, La, theta, x, y; /* [counts] per the IDENT scaling */
    int32_t i_leg_mA, i_hip_mA; /* measured motor currents [mA] */
    int32_t contact;            /* foot switch closed: non-zero */
    int32_t faults;             /* active enum frank_fault bits */
} frank_sample;

/* The hardware abstraction: five functions and a context pointer. */
typedef struct {
    void *ctx;
    /* Sample encoders, contact switch and currents (once per tick, just before TELEMETRY). */
    void (*read_sensors)(void *ctx, frank_sample *out);
    /* Set the two motor current setpoints [mA], held until the next call. Called on every
     * change and every tick; values are always within +-u_max_mA. */
    void (*set_currents)(void *ctx, int16_t u_leg_mA, int16_t u_hip_mA);
    /* Free-running microsecond clock; wraps at 2^32 (all comparisons are modular). */
    uint32_t (*micros)(void *ctx);
    /* Queue one whole frame (delimiters included) for the link. Must not block: drop it if
     * the link cannot take it now (docs/protocol.md §7 "Rates"). */
    void (*send)(void *ctx, const uint8_t *frame, size_t n);
    /* Optional (NULL on hardware): fault injection for test ports. Called for each good
     * host->device frame before it is acted on; return 0 to lose it. */
    int (*rx_filter)(void *ctx, uint8_t type, uint16_t seq);
} frank_hal;

typedef struct {
    double counts_per_unit; /* finite, non-zero */
    int32_t offset;         /* [counts] */
} frank_scale;

typedef struct {
    uint32_t device_id;
    uint8_t fw_major, fw_minor, fw_patch;
    uint8_t proto_major, proto_minor; /* normally FRANK_PROTO_*; overridable to test a mismatch */
    uint8_t horizon_max;              /* predicted setpoints accepted per COMMAND (1.1), <= FRANK_HORIZON_CAP */
    uint16_t tick_rate_hz;
    uint16_t watchdog_ms;
    int32_t u_max_mA;        /* command clamp, 1..32767 */
    int32_t overcurrent_mA;  /* measured-current trip level */
    frank_scale scale[5];    /* L, La, theta, x, y */
} frank_config;

/* Streaming COBS frame decoder with the protocol's counting rules (FrameDecoder in protocol.py). */
typedef struct {
    uint8_t buf[FRANK_MAX_ENCODED];
    uint8_t body[FRANK_MAX_ENCODED]; /* decoded; 257 encoded bytes decode to at most 256 */
    uint16_t len;
    uint8_t overflow;
    uint32_t frames, crc_errors, malformed, unknown_type;
} frank_decoder;

typedef struct {
    uint16_t last;
    uint8_t has_last;
    uint32_t lost, reordered, discontinuities;
} frank_seq;

typedef struct {
    uint32_t rx_unexpected, hellos, commands_received, commands_applied, watchdog_trips, ticks;
    /* 1.1: ticks that started without the answer to the previous TELEMETRY, played from the
     * horizon / holding its last entry; COMMANDs accepted late / with their horizon passed */
    uint32_t horizon_ticks, held_ticks, late_commands, expired_commands;
} frank_stats;

typedef struct {
    const frank_hal *hal;
    frank_config cfg;
    frank_decoder dec;
    frank_seq rx_seq;
    frank_stats stats;
    uint32_t boot_us;
    uint32_t last_cmd_us;  /* when the last COMMAND was accepted */
    uint32_t deadline_us;  /* the watchdog trips at the first check after this (§8, §5a item 3) */
    uint32_t tick_n;       /* ticks since boot */
    uint16_t tx_seq;
    uint16_t last_cmd_seq;
    uint16_t faults;       /* latched */
    uint16_t active_faults;/* conditions seen at the last tick */
    uint8_t armed, session;
    int16_t setpoint[2];   /* applied now [mA] */
    /* Command horizon (1.1, §5a): E[0..h] of the active command, clamped; since = ticks since
     * the TELEMETRY it answers (its lag now, saturating at FRANK_SEQ_RING). n_entries = 0: none. */
    int16_t entries[FRANK_HORIZON_CAP + 1u][2];
    uint8_t n_entries;
    uint8_t since;
    int32_t tel_seqs[FRANK_SEQ_RING]; /* seq of the TELEMETRY sent at tick n (n mod 64), -1: none */
    uint8_t tx[FRANK_TX_MAX];
} frank_dev;

/* Framing, usable on their own (the fuzz target and the host-side tests use them). */
uint16_t frank_crc16(const uint8_t *p, size_t n);
size_t frank_cobs_encode(const uint8_t *in, size_t n, uint8_t *out);
/* Returns the decoded length, or -1 if the encoding is truncated. out holds >= n bytes. */
int frank_cobs_decode(const uint8_t *in, size_t n, uint8_t *out);

/* Verdicts of frank_decode_body, mirroring protocol.decode_body. */
enum frank_verdict { FRANK_V_GOOD = 0, FRANK_V_UNKNOWN = 1, FRANK_V_FOREIGN = 2, FRANK_V_CRC = 3,
                     FRANK_V_MALFORMED = 4 };
/* Classify one COBS-decoded body (CRC before anything else, then layouts). */
int frank_decode_body(const uint8_t *body, size_t n);
/* Payload length of a known type's layout, or -1 for an unknown type. */
int frank_layout_len(uint8_t type);

void frank_decoder_reset(frank_decoder *d);
/* Feed bytes; calls on_frame(ctx, body, n, verdict) for each good, unknown-type or
 * foreign-version frame (never for a dropped one). Returns the number of such frames. */
typedef void (*frank_frame_cb)(void *ctx, const uint8_t *body, size_t n, int verdict);
size_t frank_decoder_feed(frank_decoder *d, const uint8_t *data, size_t n, frank_frame_cb on_frame, void *ctx);

/* The device. */
void frank_init(frank_dev *dev, const frank_hal *hal, const frank_config *cfg);
/* A reboot of the protocol state (RESET latched, disarmed, seq 0); diagnostic counters kept. */
void frank_boot(frank_dev *dev);
void frank_rx(frank_dev *dev, const uint8_t *data, size_t n);
void frank_tick(frank_dev *dev, int link_up);
void frank_poll(frank_dev *dev);
/* Zero, disarm and latch WATCHDOG now, whatever the clock says (a second watchdog on
 * another clock, e.g. the lockstep emulator's wall-clock one). */
void frank_trip_watchdog(frank_dev *dev);

#endif
