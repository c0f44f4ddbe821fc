/* POSIX port: the portable core as a shared library for frankctl's emulator (ctypes,
 * frankctl/hardware/cdevice.py). The HAL's functions call back into the host process: the
 * simulator is the plant, and the emulator's clock (wall or simulated time) is the
 * microsecond clock, handed in with every call. */
#include "../core/frank.h"

#include <string.h>

typedef void (*fp_read_fn)(frank_sample *out);
typedef void (*fp_set_fn)(int32_t u_leg_mA, int32_t u_hip_mA);
typedef void (*fp_send_fn)(const uint8_t *frame, size_t n);
typedef int (*fp_filter_fn)(int32_t type, int32_t seq);

typedef struct {
    frank_dev dev;
    frank_hal hal;
    uint32_t now;
    fp_read_fn read;
    fp_set_fn set;
    fp_send_fn send;
    fp_filter_fn filter;
} fp_device;

static void hal_read(void *ctx, frank_sample *out) { ((fp_device *)ctx)->read(out); }
static void hal_set(void *ctx, int16_t a, int16_t b) { ((fp_device *)ctx)->set(a, b); }
static uint32_t hal_micros(void *ctx) { return ((fp_device *)ctx)->now; }
static void hal_send(void *ctx, const uint8_t *f, size_t n) { ((fp_device *)ctx)->send(f, n); }
static int hal_filter(void *ctx, uint8_t type, uint16_t seq) { return ((fp_device *)ctx)->filter(type, seq); }

size_t fp_size(void) { return sizeof(fp_device); }
size_t fp_config_size(void) { return sizeof(frank_config); }
size_t fp_sample_size(void) { return sizeof(frank_sample); }

void fp_init(fp_device *d, const frank_config *cfg, fp_read_fn r, fp_set_fn s, fp_send_fn t, fp_filter_fn f,
             uint32_t now) {
    memset(d, 0, sizeof *d);
    d->read = r;
    d->set = s;
    d->send = t;
    d->filter = f;
    d->now = now;
    d->hal.ctx = d;
    d->hal.read_sensors = hal_read;
    d->hal.set_currents = hal_set;
    d->hal.micros = hal_micros;
    d->hal.send = hal_send;
    d->hal.rx_filter = f ? hal_filter : NULL;
    frank_init(&d->dev, &d->hal, cfg);
}

void fp_rx(fp_device *d, uint32_t now, const uint8_t *data, size_t n) { d->now = now; frank_rx(&d->dev, data, n); }
void fp_tick(fp_device *d, uint32_t now, int link_up) { d->now = now; frank_tick(&d->dev, link_up); }
void fp_poll(fp_device *d, uint32_t now) { d->now = now; frank_poll(&d->dev); }
void fp_boot(fp_device *d, uint32_t now) { d->now = now; frank_boot(&d->dev); }
void fp_trip_watchdog(fp_device *d) { frank_trip_watchdog(&d->dev); }

/* State for the host side, by name (cdevice.py holds the same list). */
enum {
    K_ARMED, K_SESSION, K_FAULTS, K_ACTIVE_FAULTS, K_SP_LEG, K_SP_HIP, K_LAST_CMD_US, K_LAST_CMD_SEQ, K_TX_SEQ,
    K_BOOT_US, K_RX_LOST, K_RX_REORDERED, K_RX_DISCONT, K_RX_UNEXPECTED, K_HELLOS, K_CMD_RECEIVED, K_CMD_APPLIED,
    K_WATCHDOG_TRIPS, K_TICKS, K_CRC_ERRORS, K_MALFORMED, K_FRAMES, K_UNKNOWN, K_DEADLINE_US, K_TICK_N,
    K_N_ENTRIES, K_SINCE, K_HORIZON_TICKS, K_HELD_TICKS, K_LATE_COMMANDS, K_EXPIRED_COMMANDS,
    K_COUNT
};

int fp_key_count(void) { return K_COUNT; }

int64_t fp_get(const fp_device *d, int key) {
    const frank_dev *v = &d->dev;
    switch (key) {
    case K_ARMED: return v->armed;
    case K_SESSION: return v->session;
    case K_FAULTS: return v->faults;
    case K_ACTIVE_FAULTS: return v->active_faults;
    case K_SP_LEG: return v->setpoint[0];
    case K_SP_HIP: return v->setpoint[1];
    case K_LAST_CMD_US: return v->last_cmd_us;
    case K_LAST_CMD_SEQ: return v->last_cmd_seq;
    case K_TX_SEQ: return v->tx_seq;
    case K_BOOT_US: return v->boot_us;
    case K_RX_LOST: return v->rx_seq.lost;
    case K_RX_REORDERED: return v->rx_seq.reordered;
    case K_RX_DISCONT: return v->rx_seq.discontinuities;
    case K_RX_UNEXPECTED: return v->stats.rx_unexpected;
    case K_HELLOS: return v->stats.hellos;
    case K_CMD_RECEIVED: return v->stats.commands_received;
    case K_CMD_APPLIED: return v->stats.commands_applied;
    case K_WATCHDOG_TRIPS: return v->stats.watchdog_trips;
    case K_TICKS: return v->stats.ticks;
    case K_CRC_ERRORS: return v->dec.crc_errors;
    case K_MALFORMED: return v->dec.malformed;
    case K_FRAMES: return v->dec.frames;
    case K_UNKNOWN: return v->dec.unknown_type;
    case K_DEADLINE_US: return v->deadline_us;
    case K_TICK_N: return v->tick_n;
    case K_N_ENTRIES: return v->n_entries;
    case K_SINCE: return v->since;
    case K_HORIZON_TICKS: return v->stats.horizon_ticks;
    case K_HELD_TICKS: return v->stats.held_ticks;
    case K_LATE_COMMANDS: return v->stats.late_commands;
    case K_EXPIRED_COMMANDS: return v->stats.expired_commands;
    default: return -1;
    }
}

/* All of them in one call (the emulator reads the counters several times per tick). */
void fp_get_all(const fp_device *d, int64_t *out, int n) {
    int k;
    for (k = 0; k < n; k++) out[k] = fp_get(d, k);
}

/* The decoder alone, for the verdict comparison with protocol.FrameDecoder. */
size_t fp_decoder_size(void) { return sizeof(frank_decoder); }
void fp_decoder_init(frank_decoder *d) { memset(d, 0, sizeof *d); }
typedef void (*fp_frame_fn)(const uint8_t *body, size_t n, int verdict);
typedef struct { fp_frame_fn fn; } fwd;
static void fwd_frame(void *ctx, const uint8_t *body, size_t n, int verdict) { ((fwd *)ctx)->fn(body, n, verdict); }
size_t fp_decoder_feed(frank_decoder *d, const uint8_t *data, size_t n, fp_frame_fn cb) {
    fwd f;
    f.fn = cb;
    return frank_decoder_feed(d, data, n, cb ? fwd_frame : NULL, &f);
}
void fp_decoder_counts(const frank_decoder *d, uint32_t out[4]) {
    out[0] = d->frames; out[1] = d->crc_errors; out[2] = d->malformed; out[3] = d->unknown_type;
}
