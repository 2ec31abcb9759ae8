// The transmit ring's size and place, which the UDRE interrupt (uart_isr.S), the frame
// queue (uart_frame.S) and uart.cpp share. The buffer absorbs bursts of samples that come
// closer than the line can carry: RAW + ATTITUDE are 72 bytes a sample.
#pragma once
#include <avr/io.h>

#define FX_UART_TX_SIZE 256  // the Uno's 2 KB: the stack needs the rest (the Mega alike)
// The ring is RAM's top page, above the stack (clock.cpp starts the stack below it):
// page-aligned, a slot's address is its byte index with the page as high byte, which the
// interrupt reads and wraps with no addition. (A linked array fell at an address that was
// not.)
#define FX_UART_TX_AT (RAMEND + 1 - FX_UART_TX_SIZE)
#if (FX_UART_TX_AT & 0xFF) != 0
#error "the transmit ring must be a whole page"
#endif
