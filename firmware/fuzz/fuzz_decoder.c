/* libFuzzer target for the firmware's receive path (build: make fuzz; clang
 * -fsanitize=fuzzer,address,undefined). Each input is a byte stream cut into chunks; it goes
 * through the streaming decoder and through a whole device (stub HAL, ticks in between).
 * Aborts (a finding) if
 *   - any frame the decoder hands on is not a well-formed body: length 5..255, CRC matching,
 *     the verdict of frank_decode_body, a known type at least its layout long, and its COBS
 *     encoding zero-free and decoding back to the same bytes (no corrupted frame accepted
 *     other than one whose corruption produced a valid CRC, which is a valid frame);
 *   - the decoder's buffer passes 257 bytes;
 *   - the device sets more than u_max, is armed without a session or with a fault latched,
 *     or sends a frame that does not decode cleanly;
 *   - AddressSanitizer or UBSan sees a memory error or undefined behaviour.
 * At exit it prints how many frames (delimited runs) it judged, for docs/firmware.md. */
#include "../core/frank.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

static unsigned long long runs, accepted, inputs, dev_frames;

static void report(void) {
    fprintf(stderr, "fuzz_decoder: %llu inputs, %llu frames judged, %llu accepted (all well-formed), "
                    "%llu device frames checked\n", inputs, runs, accepted, dev_frames);
}

int LLVMFuzzerInitialize(int *argc, char ***argv) {
    (void)argc; (void)argv;
    atexit(report);
    return 0;
}

static void check_frame(void *ctx, const uint8_t *body, size_t n, int verdict) {
    uint8_t enc[FRANK_MAX_ENCODED + 8], back[FRANK_MAX_ENCODED + 8];
    size_t m, i;
    int k, need;
    (void)ctx;
    accepted++;
    if (n < 5 || n > FRANK_MAX_BODY) abort();
    if (frank_crc16(body, n - 2) != (uint16_t)(body[n - 2] | (body[n - 1] << 8))) abort();
    if (frank_decode_body(body, n) != verdict) abort();
    if (verdict != FRANK_V_GOOD && verdict != FRANK_V_UNKNOWN && verdict != FRANK_V_FOREIGN) abort();
    need = frank_layout_len(body[0]);
    if (verdict == FRANK_V_GOOD && (need < 0 || n - 5 < (size_t)need)) abort();
    if (verdict == FRANK_V_UNKNOWN && need >= 0) abort();
    m = frank_cobs_encode(body, n, enc);
    if (m != n + 1) abort(); /* a body of up to 254 bytes grows by one; 255 by two */
    for (i = 0; i < m; i++)
        if (enc[i] == 0) abort();
    k = frank_cobs_decode(enc, m, back);
    if (k != (int)n || memcmp(back, body, n) != 0) abort();
}

/* the device's stub HAL */
static uint32_t now;
static int16_t set_leg, set_hip;
static frank_decoder out_dec;
static void hal_read(void *c, frank_sample *s) {
    (void)c;
    memset(s, 0, sizeof *s);
    s->L = 108600;
    s->i_leg_mA = set_leg;
    s->i_hip_mA = set_hip;
}
static void hal_set(void *c, int16_t a, int16_t b) { (void)c; set_leg = a; set_hip = b; }
static uint32_t hal_micros(void *c) { (void)c; return now; }
static void hal_send(void *c, const uint8_t *f, size_t n) {
    (void)c;
    dev_frames++;
    if (n < 2 || f[0] != 0 || f[n - 1] != 0) abort();
    frank_decoder_feed(&out_dec, f, n, NULL, NULL);
}
static const frank_hal hal = {NULL, hal_read, hal_set, hal_micros, hal_send, NULL};

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size) {
    static frank_decoder dec;
    static frank_dev dev;
    frank_config cfg;
    size_t i, step;
    unsigned j;
    inputs++;
    if (size == 0) return 0;
    memset(&cfg, 0, sizeof cfg);
    cfg.device_id = 1; cfg.proto_major = FRANK_PROTO_MAJOR; cfg.proto_minor = FRANK_PROTO_MINOR;
    cfg.horizon_max = (uint8_t)(data[0] % (FRANK_HORIZON_CAP + 1)); cfg.tick_rate_hz = 1000; cfg.watchdog_ms = 5;
    cfg.u_max_mA = 10000; cfg.overcurrent_mA = 12000;
    for (j = 0; j < 5; j++) cfg.scale[j].counts_per_unit = 1e6;
    memset(&dec, 0, sizeof dec);
    memset(&out_dec, 0, sizeof out_dec);
    now = 0;
    frank_init(&dev, &hal, &cfg);
    step = 1u + data[0] % 61u;
    for (i = 1; i < size; i += step) {
        size_t n = size - i < step ? size - i : step;
        unsigned long long before = dec.frames + dec.crc_errors + dec.malformed + dec.unknown_type;
        frank_decoder_feed(&dec, data + i, n, check_frame, NULL);
        if (dec.len > FRANK_MAX_ENCODED) abort();
        runs += dec.frames + dec.crc_errors + dec.malformed + dec.unknown_type - before;
        now += 300u * (data[i] & 7u);
        frank_rx(&dev, data + i, n);
        if (data[i] & 8u) frank_tick(&dev, 1);
        if (dev.setpoint[0] > 10000 || dev.setpoint[0] < -10000 || dev.setpoint[1] > 10000 || dev.setpoint[1] < -10000)
            abort();
        if (dev.armed && (!dev.session || dev.faults)) abort();
    }
    if (out_dec.crc_errors || out_dec.malformed) abort();
    return 0;
}
