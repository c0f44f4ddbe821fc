/* Vector table and reset handler for the bare-metal size build (no libc: -nostdlib). */
#include <stddef.h>
#include <stdint.h>

extern uint32_t _sidata, _sdata, _edata, _sbss, _ebss, _estack;
int main(void);
void SysTick_Handler(void);
void USART_IRQHandler(void);

void Reset_Handler(void) {
    uint32_t *src = &_sidata, *dst = &_sdata;
    while (dst < &_edata) *dst++ = *src++;
    for (dst = &_sbss; dst < &_ebss;) *dst++ = 0;
    /* enable the FPU (CP10, CP11): -mfloat-abi=hard code may use it */
    *(volatile uint32_t *)0xE000ED88u |= 0xFu << 20;
    main();
    for (;;) {}
}

static void Default_Handler(void) { for (;;) {} }

__attribute__((section(".isr_vector"), used)) static void (*const vectors[])(void) = {
    (void (*)(void))(uintptr_t)&_estack, Reset_Handler, Default_Handler, Default_Handler, Default_Handler,
    Default_Handler, Default_Handler, 0, 0, 0, 0, Default_Handler, Default_Handler, 0, Default_Handler,
    SysTick_Handler, USART_IRQHandler,
};

/* The compiler may emit calls to these for struct copies and clears; the core itself uses
 * memcpy and memset from <string.h>, which a hosted toolchain's libc also provides. */
void *memcpy(void *d, const void *s, size_t n) {
    uint8_t *o = (uint8_t *)d;
    const uint8_t *i = (const uint8_t *)s;
    while (n--) *o++ = *i++;
    return d;
}

void *memset(void *d, int c, size_t n) {
    uint8_t *o = (uint8_t *)d;
    while (n--) *o++ = (uint8_t)c;
    return d;
}
