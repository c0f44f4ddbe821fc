/* FRANK reference firmware core: framing, sequence rules and the device state machine of
 * docs/protocol.md. frankctl/hardware/protocol.py and device.py are the Python reference
 * implementations; tests/firmware/ checks this code against them frame by frame. */
#include "frank.h"

#include <string.h>

/* ---- little-endian helpers: explicit bytes, so the core does not care about host order */

static void put_u16(uint8_t *p, uint16_t v) { p[0] = (uint8_t)v; p[1] = (uint8_t)(v >> 8); }
static void put_u32(uint8_t *p, uint32_t v) {
    p[0] = (uint8_t)v; p[1] = (uint8_t)(v >> 8); p[2] = (uint8_t)(v >> 16); p[3] = (uint8_t)(v >> 24);
}
static uint16_t get_u16(const uint8_t *p) { return (uint16_t)(p[0] | (p[1] << 8)); }
static int16_t get_i16(const uint8_t *p) { /* two's complement without implementation-defined casts */
    uint16_t u = get_u16(p);
    return (int16_t)(u >= 0x8000u ? (int32_t)u - 65536 : (int32_t)u);
}
static uint32_t get_u32(const uint8_t *p) {
    return (uint32_t)p[0] | ((uint32_t)p[1] << 8) | ((uint32_t)p[2] << 16) | ((uint32_t)p[3] << 24);
}
static uint64_t get_u64(const uint8_t *p) { return (uint64_t)get_u32(p) | ((uint64_t)get_u32(p + 4) << 32); }
static void put_f64(uint8_t *p, double v) {
    /* IEEE-754 binary64 with the same byte order as uint64_t (true on every Cortex-M and x86) */
    uint64_t u;
    memcpy(&u, &v, sizeof u);
    put_u32(p, (uint32_t)u);
    put_u32(p + 4, (uint32_t)(u >> 32));
}
static int16_t sat16(int32_t v) { return (int16_t)(v > 32767 ? 32767 : v < -32768 ? -32768 : v); }
static int32_t iabs32(int32_t v) { return v < 0 ? -v : v; }

/* ---- CRC-16/CCITT-FALSE and COBS (docs/protocol.md §2) */

uint16_t frank_crc16(const uint8_t *p, size_t n) {
    uint16_t crc = 0xFFFF;
    while (n--) {
        int i;
        crc ^= (uint16_t)((uint16_t)(*p++) << 8);
        for (i = 0; i < 8; i++)
            crc = (crc & 0x8000) ? (uint16_t)((crc << 1) ^ 0x1021) : (uint16_t)(crc << 1);
    }
    return crc;
}

size_t frank_cobs_encode(const uint8_t *in, size_t n, uint8_t *out) {
    size_t code_i = 0, o = 1, i;
    uint8_t code = 1;
    for (i = 0; i < n; i++) {
        if (in[i] == 0) { out[code_i] = code; code_i = o++; code = 1; continue; }
        out[o++] = in[i];
        if (++code == 0xFF) { out[code_i] = code; code_i = o++; code = 1; }
    }
    out[code_i] = code;
    return o;
}

int frank_cobs_decode(const uint8_t *in, size_t n, uint8_t *out) {
    /* The Python cobs package's rules: a code byte k copies k-1 bytes, then an implied zero
     * unless k == 0xFF or the input ends; running past the end is the only error (the input
     * never holds 0x00: the caller split on it). */
    size_t i = 0, o = 0;
    if (n == 0) return 0;
    for (;;) {
        size_t code = in[i++], end = i + code - 1;
        if (code == 0 || end > n) return -1;
        while (i < end) out[o++] = in[i++];
        if (i >= n) break;
        if (code < 0xFF) out[o++] = 0;
    }
    return (int)o;
}

/* ---- layouts (docs/protocol.md §5); a payload may be longer (newer minor version) */

#define HDR 3u
#define CRCLEN 2u
#define HELLO_LEN 6
#define IDENT_LEN_1_0 79
#define IDENT_LEN 80       /* 1.1: + u8 horizon_max */
#define ACK_LEN 7
#define TELEMETRY_LEN 35
#define COMMAND_LEN 7      /* the 1.0 part; 1.1 appends u8 horizon_n and n x (i16, i16) */

int frank_layout_len(uint8_t type) {
    switch (type) {
    case FRANK_HELLO: return HELLO_LEN;
    case FRANK_ARM: case FRANK_DISARM: case FRANK_CLEAR_FAULT: return 0;
    case FRANK_COMMAND: return COMMAND_LEN;
    case FRANK_IDENT: return IDENT_LEN_1_0;
    case FRANK_ACK: return ACK_LEN;
    case FRANK_TELEMETRY: return TELEMETRY_LEN;
    default: return -1;
    }
}

static int f64_usable(uint64_t bits) {
    /* finite (exponent not all ones) and non-zero (either sign) */
    return ((bits >> 52) & 0x7FF) != 0x7FF && (bits & 0x7FFFFFFFFFFFFFFFull) != 0;
}

int frank_decode_body(const uint8_t *body, size_t n) {
    size_t plen;
    int need;
    uint8_t type;
    if (n < HDR + CRCLEN) return FRANK_V_MALFORMED;
    if (frank_crc16(body, n - CRCLEN) != get_u16(body + n - CRCLEN)) return FRANK_V_CRC;
    type = body[0];
    plen = n - HDR - CRCLEN;
    need = frank_layout_len(type);
    if (need < 0) return FRANK_V_UNKNOWN;
    if ((type == FRANK_HELLO || type == FRANK_IDENT) && plen >= 2 && body[HDR] != FRANK_PROTO_MAJOR)
        return FRANK_V_FOREIGN; /* the first two payload bytes never move: report, not drop */
    if (plen < (size_t)need) return FRANK_V_MALFORMED;
    if (type == FRANK_IDENT) {
        int ch;
        for (ch = 0; ch < 5; ch++)
            if (!f64_usable(get_u64(body + HDR + 19 + 12 * ch))) return FRANK_V_MALFORMED;
    }
    if (type == FRANK_COMMAND && plen > COMMAND_LEN &&
        plen < COMMAND_LEN + 1u + 4u * (size_t)body[HDR + COMMAND_LEN])
        return FRANK_V_MALFORMED; /* a horizon cut short is never used in part (§5) */
    return FRANK_V_GOOD;
}

/* ---- streaming decoder */

void frank_decoder_reset(frank_decoder *d) { d->len = 0; d->overflow = 0; }

size_t frank_decoder_feed(frank_decoder *d, const uint8_t *data, size_t n, frank_frame_cb on_frame, void *ctx) {
    size_t i, got = 0;
    for (i = 0; i < n; i++) {
        uint8_t b = data[i];
        int blen, v;
        if (b != 0) {
            if (d->overflow) continue;
            if (d->len == FRANK_MAX_ENCODED) { d->len = 0; d->overflow = 1; continue; }
            d->buf[d->len++] = b;
            continue;
        }
        if (d->overflow) { /* a run too long to be a frame: counted once, at its delimiter */
            d->overflow = 0;
            d->malformed++;
            continue;
        }
        if (d->len == 0) continue; /* back-to-back delimiters: the normal gap */
        blen = frank_cobs_decode(d->buf, d->len, d->body);
        d->len = 0;
        if (blen < 0 || blen > (int)FRANK_MAX_BODY) { d->malformed++; continue; }
        v = frank_decode_body(d->body, (size_t)blen);
        if (v == FRANK_V_CRC) { d->crc_errors++; continue; }
        if (v == FRANK_V_MALFORMED) { d->malformed++; continue; }
        if (v == FRANK_V_UNKNOWN) d->unknown_type++;
        else d->frames++;
        got++;
        if (on_frame) on_frame(ctx, d->body, (size_t)blen, v);
    }
    return got;
}

/* ---- sequence numbers (docs/protocol.md §3) */

enum { SEQ_NEW, SEQ_STALE, SEQ_RESYNC };

static int seq_observe(frank_seq *s, uint16_t seq) {
    uint16_t d;
    if (!s->has_last) { s->has_last = 1; s->last = seq; return SEQ_RESYNC; }
    d = (uint16_t)(seq - s->last);
    if (d >= 1 && d <= 1000) { s->lost += (uint32_t)(d - 1); s->last = seq; return SEQ_NEW; }
    if (d == 0 || d >= 65536 - 32) { s->reordered++; return SEQ_STALE; }
    s->discontinuities++;
    s->last = seq;
    return SEQ_RESYNC;
}

/* ---- the device */

static uint32_t now_us(frank_dev *dev) { return dev->hal->micros(dev->hal->ctx); }

static void apply(frank_dev *dev) { dev->hal->set_currents(dev->hal->ctx, dev->setpoint[0], dev->setpoint[1]); }

static void send(frank_dev *dev, uint8_t type, const uint8_t *payload, size_t plen) {
    uint8_t body[HDR + IDENT_LEN + CRCLEN]; /* IDENT is the longest payload the device sends */
    size_t n;
    body[0] = type;
    put_u16(body + 1, dev->tx_seq);
    if (plen) memcpy(body + HDR, payload, plen);
    put_u16(body + HDR + plen, frank_crc16(body, HDR + plen));
    dev->tx_seq = (uint16_t)(dev->tx_seq + 1u);
    dev->tx[0] = 0;
    n = frank_cobs_encode(body, HDR + plen + CRCLEN, dev->tx + 1);
    dev->tx[n + 1] = 0;
    dev->hal->send(dev->hal->ctx, dev->tx, n + 2);
}

static void clear_horizon(frank_dev *dev) { dev->n_entries = 0; dev->since = 0; }

static void disarm(frank_dev *dev) {
    dev->armed = 0;
    clear_horizon(dev);
    dev->setpoint[0] = dev->setpoint[1] = 0;
    apply(dev);
}

static void latch_watchdog(frank_dev *dev) {
    dev->faults |= FRANK_F_WATCHDOG;
    dev->stats.watchdog_trips++;
    disarm(dev);
}

static uint32_t tick_us(const frank_dev *dev) { return 1000000u / dev->cfg.tick_rate_hz; }
static uint32_t watchdog_us(const frank_dev *dev) { return (uint32_t)dev->cfg.watchdog_ms * 1000u; }

/* Past the deadline: the modular difference read as signed, so a tick stamped with its nominal
 * time just before a COMMAND accepted a little later is not 71 minutes of silence. */
static void check_watchdog(frank_dev *dev, uint32_t now) {
    uint32_t past = now - dev->deadline_us;
    if (dev->armed && past != 0 && past < 0x80000000u) latch_watchdog(dev);
}

void frank_trip_watchdog(frank_dev *dev) {
    if (dev->armed) latch_watchdog(dev);
}

void frank_poll(frank_dev *dev) { check_watchdog(dev, now_us(dev)); }

void frank_boot(frank_dev *dev) {
    dev->boot_us = now_us(dev);
    dev->armed = 0;
    dev->session = 0;
    dev->faults = FRANK_F_RESET; /* every boot reports itself until CLEAR_FAULT */
    dev->active_faults = 0;
    dev->setpoint[0] = dev->setpoint[1] = 0;
    clear_horizon(dev);
    dev->last_cmd_us = dev->boot_us;
    dev->deadline_us = dev->boot_us + watchdog_us(dev);
    dev->last_cmd_seq = 0;
    dev->tx_seq = 0;
    dev->tick_n = 0;
    {
        unsigned j;
        for (j = 0; j < FRANK_SEQ_RING; j++) dev->tel_seqs[j] = -1;
    }
    frank_decoder_reset(&dev->dec);
    dev->rx_seq.has_last = 0;
    apply(dev);
}

void frank_init(frank_dev *dev, const frank_hal *hal, const frank_config *cfg) {
    memset(dev, 0, sizeof *dev);
    dev->hal = hal;
    dev->cfg = *cfg;
    if (dev->cfg.horizon_max > FRANK_HORIZON_CAP) dev->cfg.horizon_max = FRANK_HORIZON_CAP;
    if (dev->cfg.tick_rate_hz == 0) dev->cfg.tick_rate_hz = 1000;
    frank_boot(dev);
}

static void ack(frank_dev *dev, uint8_t type, uint16_t seq, uint8_t status) {
    uint8_t p[ACK_LEN];
    p[0] = type;
    put_u16(p + 1, seq);
    p[3] = status;
    put_u16(p + 4, dev->faults);
    p[6] = dev->armed ? 1 : 0;
    send(dev, FRANK_ACK, p, sizeof p);
}

/* What IDENT announces and the device plays: nothing for a device of minor version 0. */
static uint8_t stored_horizon(const frank_dev *dev) { return dev->cfg.proto_minor >= 1 ? dev->cfg.horizon_max : 0; }

static void ident(frank_dev *dev, uint32_t nonce) {
    const frank_config *c = &dev->cfg;
    uint8_t p[IDENT_LEN];
    int ch;
    p[0] = c->proto_major;
    p[1] = c->proto_minor;
    p[2] = c->fw_major;
    p[3] = c->fw_minor;
    p[4] = c->fw_patch;
    put_u32(p + 5, c->device_id);
    put_u32(p + 9, nonce);
    put_u16(p + 13, c->tick_rate_hz);
    put_u16(p + 15, c->watchdog_ms);
    put_u16(p + 17, (uint16_t)c->u_max_mA);
    for (ch = 0; ch < 5; ch++) {
        put_f64(p + 19 + 12 * ch, c->scale[ch].counts_per_unit);
        put_u32(p + 27 + 12 * ch, (uint32_t)c->scale[ch].offset);
    }
    p[79] = stored_horizon(dev);
    /* A device of minor version 0 sends the 1.0 layout. */
    send(dev, FRANK_IDENT, p, c->proto_minor >= 1 ? IDENT_LEN : IDENT_LEN_1_0);
}

static int16_t clamp_mA(const frank_dev *dev, int16_t v) {
    int32_t lim = dev->cfg.u_max_mA;
    return (int16_t)(v > lim ? lim : v < -lim ? -lim : v);
}

/* Ticks since the TELEMETRY answers_seq was sent, or -1 if not among the last FRANK_SEQ_RING. */
static int32_t lag_of(const frank_dev *dev, uint16_t answers_seq) {
    uint32_t j;
    for (j = 0; j < FRANK_SEQ_RING; j++)
        if (dev->tel_seqs[(dev->tick_n - j) % FRANK_SEQ_RING] == (int32_t)answers_seq) return (int32_t)j;
    return -1;
}

static void on_command(frank_dev *dev, uint16_t seq, const uint8_t *p, size_t plen, uint32_t now) {
    size_t k, n = 0;
    int32_t lag;
    uint32_t h;
    check_watchdog(dev, now); /* a command arriving after the deadline must not move anything */
    dev->stats.commands_received++;
    dev->last_cmd_us = now;
    dev->last_cmd_seq = seq;
    dev->deadline_us = now + watchdog_us(dev);
    if (!dev->armed) return; /* not stored: nothing from before an ARM is played after it */
    if (plen > COMMAND_LEN) n = p[COMMAND_LEN]; /* complete: the decoder checked */
    if (n > stored_horizon(dev)) n = stored_horizon(dev);
    /* a newer command replaces the whole horizon of the previous one (§5a item 2) */
    dev->entries[0][0] = clamp_mA(dev, get_i16(p));
    dev->entries[0][1] = clamp_mA(dev, get_i16(p + 2));
    for (k = 0; k < n; k++) {
        dev->entries[k + 1][0] = clamp_mA(dev, get_i16(p + COMMAND_LEN + 1 + 4 * k));
        dev->entries[k + 1][1] = clamp_mA(dev, get_i16(p + COMMAND_LEN + 3 + 4 * k));
    }
    dev->n_entries = (uint8_t)(n + 1);
    h = (uint32_t)n;
    lag = lag_of(dev, get_u16(p + 5));
    if (lag < 0 || (uint32_t)lag > h) {
        /* the whole horizon has passed: hold the last entry, deadline as in 1.0 (§5a item 4) */
        dev->since = (uint8_t)(lag < 0 ? (int32_t)FRANK_SEQ_RING : lag);
        dev->stats.expired_commands++;
    } else {
        dev->since = (uint8_t)lag;
        dev->deadline_us += (h - (uint32_t)lag) * tick_us(dev);
    }
    if (lag != 0) dev->stats.late_commands++;
    k = dev->since < h ? dev->since : h;
    dev->setpoint[0] = dev->entries[k][0];
    dev->setpoint[1] = dev->entries[k][1];
    dev->stats.commands_applied++;
    apply(dev);
}

/* At a tick: the next entry of the active command, the last one held (§5a item 2). */
static void play_next(frank_dev *dev) {
    uint32_t h, k;
    if (!(dev->armed && dev->n_entries)) return;
    h = (uint32_t)dev->n_entries - 1u;
    if (dev->since >= 1) { /* the period that just ended got no answer of its own: entry since ran it */
        if (dev->since <= h) dev->stats.horizon_ticks++;
        else dev->stats.held_ticks++;
    }
    if (dev->since < FRANK_SEQ_RING) dev->since++;
    k = dev->since < h ? dev->since : h;
    dev->setpoint[0] = dev->entries[k][0];
    dev->setpoint[1] = dev->entries[k][1];
}

typedef struct { frank_dev *dev; uint32_t now; } rx_ctx;

static void on_frame(void *vctx, const uint8_t *body, size_t n, int verdict) {
    rx_ctx *rc = (rx_ctx *)vctx;
    frank_dev *dev = rc->dev;
    uint8_t type = body[0];
    uint16_t seq = get_u16(body + 1);
    const uint8_t *p = body + HDR;
    size_t plen = n - HDR - CRCLEN;
    if (type == FRANK_IDENT || type == FRANK_ACK || type == FRANK_TELEMETRY) {
        dev->stats.rx_unexpected++;
        return;
    }
    if (dev->hal->rx_filter && !dev->hal->rx_filter(dev->hal->ctx, type, seq)) return;
    if (type == FRANK_HELLO) {
        /* a new session: whoever was driving before is gone, so nothing keeps moving */
        uint32_t nonce = plen >= 6 ? get_u32(p + 2) : 0;
        dev->rx_seq.has_last = 1;
        dev->rx_seq.last = seq;
        disarm(dev);
        dev->session = (verdict == FRANK_V_GOOD && p[0] == dev->cfg.proto_major) ? 1 : 0;
        ident(dev, nonce);
        dev->stats.hellos++;
        return;
    }
    if (seq_observe(&dev->rx_seq, seq) == SEQ_STALE) return; /* never act on an old frame */
    switch (verdict == FRANK_V_UNKNOWN ? 0 : type) {
    case FRANK_COMMAND:
        on_command(dev, seq, p, plen, rc->now);
        break;
    case FRANK_ARM:
        if (!dev->session) ack(dev, type, seq, FRANK_ACK_REFUSED_NO_SESSION);
        else if (dev->faults) ack(dev, type, seq, FRANK_ACK_REFUSED_FAULT);
        else {
            if (!dev->armed) {
                dev->armed = 1;
                clear_horizon(dev);
                dev->setpoint[0] = dev->setpoint[1] = 0;
                dev->last_cmd_us = rc->now;
                /* The current is zero until the first COMMAND, so the host may take as long for
                 * it as for any tick: a watchdog period plus the horizon it could have sent
                 * (docs/protocol.md section 7). A busy host's first answer is often its slowest. */
                dev->deadline_us = rc->now + watchdog_us(dev) + (uint32_t)stored_horizon(dev) * tick_us(dev);
            }
            ack(dev, type, seq, FRANK_ACK_OK);
        }
        break;
    case FRANK_DISARM:
        disarm(dev);
        ack(dev, type, seq, FRANK_ACK_OK);
        break;
    case FRANK_CLEAR_FAULT:
        dev->faults = dev->active_faults;
        ack(dev, type, seq, dev->faults ? FRANK_ACK_REFUSED_FAULT : FRANK_ACK_OK);
        break;
    default:
        ack(dev, type, seq, FRANK_ACK_UNSUPPORTED);
        break;
    }
}

void frank_rx(frank_dev *dev, const uint8_t *data, size_t n) {
    rx_ctx rc;
    rc.dev = dev;
    rc.now = now_us(dev);
    check_watchdog(dev, rc.now);
    frank_decoder_feed(&dev->dec, data, n, on_frame, &rc);
}

void frank_tick(frank_dev *dev, int link_up) {
    frank_sample s;
    uint32_t now = now_us(dev);
    uint16_t active;
    uint32_t slot;
    check_watchdog(dev, now);
    dev->stats.ticks++;
    dev->tick_n++;
    play_next(dev);
    memset(&s, 0, sizeof s);
    dev->hal->read_sensors(dev->hal->ctx, &s);
    active = (uint16_t)s.faults;
    if (iabs32(s.i_leg_mA) > dev->cfg.overcurrent_mA || iabs32(s.i_hip_mA) > dev->cfg.overcurrent_mA)
        active |= FRANK_F_OVERCURRENT;
    dev->active_faults = active;
    dev->faults |= active;
    if (dev->faults && dev->armed) disarm(dev);
    apply(dev);
    slot = dev->tick_n % FRANK_SEQ_RING;
    dev->tel_seqs[slot] = -1;
    if (link_up) {
        uint8_t p[TELEMETRY_LEN];
        uint8_t flags = (uint8_t)((dev->armed ? 1u : 0u) | (s.contact ? 2u : 0u) | (dev->session ? 4u : 0u));
        put_u32(p, now - dev->boot_us);
        put_u32(p + 4, (uint32_t)s.L);
        put_u32(p + 8, (uint32_t)s.La);
        put_u32(p + 12, (uint32_t)s.theta);
        put_u32(p + 16, (uint32_t)s.x);
        put_u32(p + 20, (uint32_t)s.y);
        put_u16(p + 24, (uint16_t)sat16(s.i_leg_mA));
        put_u16(p + 26, (uint16_t)sat16(s.i_hip_mA));
        p[28] = flags;
        put_u16(p + 29, dev->faults);
        put_u16(p + 31, dev->last_cmd_seq);
        put_u16(p + 33, (uint16_t)(dev->dec.crc_errors + dev->dec.malformed));
        dev->tel_seqs[slot] = dev->tx_seq;
        send(dev, FRANK_TELEMETRY, p, sizeof p);
    }
}
