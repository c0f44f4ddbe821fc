/* Minimal bare-metal image for a Cortex-M4F (STM32F4-class memory map): the portable core
 * behind a skeleton HAL, a 1 kHz SysTick tick and a UART receive ring drained by the main
 * loop. It builds and links with -ffreestanding -nostdlib to prove the core fits a
 * microcontroller and to report its size; the peripheral accesses are placeholders a port
 * replaces (docs/firmware.md, "Porting to STM32F4"). */
#include "../core/frank.h"

#include <string.h>

#define SYSTICK_CTRL (*(volatile uint32_t *)0xE000E010u)
#define SYSTICK_LOAD (*(volatile uint32_t *)0xE000E014u)
#define SYSTICK_VAL (*(volatile uint32_t *)0xE000E018u)
#define CORE_HZ 168000000u

/* Placeholders for the board's peripherals: a port maps these to its timers, ADC, DAC/PWM
 * and UART (or USB CDC) driver. */
static volatile int32_t enc[5];
static volatile int32_t adc_mA[2];
static volatile uint32_t gpio_in;
static volatile int16_t dac_mA[2];
static volatile uint32_t uart_dr;

static volatile uint32_t ms_ticks;

/* RX ring written by the UART interrupt, read by the main loop (single producer/consumer). */
static uint8_t rx_ring[512];
static volatile uint16_t rx_head, rx_tail;

static frank_dev dev;

static void read_sensors(void *ctx, frank_sample *s) {
    (void)ctx;
    s->L = enc[0]; s->La = enc[1]; s->theta = enc[2]; s->x = enc[3]; s->y = enc[4];
    s->i_leg_mA = adc_mA[0];
    s->i_hip_mA = adc_mA[1];
    s->contact = (int32_t)(gpio_in & 1u);
    s->faults = (gpio_in & 2u) ? FRANK_F_ESTOP : 0; /* e-stop input: latched by the core */
}

static void set_currents(void *ctx, int16_t leg, int16_t hip) { (void)ctx; dac_mA[0] = leg; dac_mA[1] = hip; }

static uint32_t micros(void *ctx) {
    /* ms counter plus the SysTick down-counter's progress; read twice across a wrap */
    uint32_t ms, val;
    (void)ctx;
    do { ms = ms_ticks; val = SYSTICK_VAL; } while (ms != ms_ticks);
    return ms * 1000u + (CORE_HZ / 1000u - 1u - val) / (CORE_HZ / 1000000u);
}

static void send(void *ctx, const uint8_t *f, size_t n) {
    /* A port hands the frame to UART DMA or USB CDC and drops it if the previous one is
     * still in flight (never block the tick). */
    size_t i;
    (void)ctx;
    for (i = 0; i < n; i++) uart_dr = f[i];
}

static const frank_hal hal = {0, read_sensors, set_currents, micros, send, 0};

static const frank_config cfg = {
    0x4B4E5246u, 1, 0, 0, FRANK_PROTO_MAJOR, FRANK_PROTO_MINOR, FRANK_HORIZON_CAP, 1000, 5, 15000, 20000,
    {{200000.0, 0}, {1000000.0, 0}, {20860.756700940907, 0}, {1000000.0, 0}, {1000000.0, 0}}};

void SysTick_Handler(void) {
    ms_ticks++;
    frank_tick(&dev, 1); /* the watchdog lives here: it runs whatever the main loop does */
}

void USART_IRQHandler(void) {
    uint16_t next = (uint16_t)((rx_head + 1u) % sizeof rx_ring);
    uint8_t b = (uint8_t)uart_dr;
    if (next != rx_tail) { rx_ring[rx_head] = b; rx_head = next; } /* full: lose the byte */
}

int main(void) {
    frank_init(&dev, &hal, &cfg);
    SYSTICK_LOAD = CORE_HZ / 1000u - 1u;
    SYSTICK_VAL = 0;
    SYSTICK_CTRL = 7u; /* core clock, interrupt, enable */
    for (;;) {
        uint8_t chunk[64];
        size_t n = 0;
        while (rx_tail != rx_head && n < sizeof chunk) {
            chunk[n++] = rx_ring[rx_tail];
            rx_tail = (uint16_t)((rx_tail + 1u) % sizeof rx_ring);
        }
        if (n) {
            /* frank_rx and frank_tick share the device state: keep the tick out meanwhile */
            __asm__ volatile("cpsid i" ::: "memory");
            frank_rx(&dev, chunk, n);
            __asm__ volatile("cpsie i" ::: "memory");
        }
    }
}
