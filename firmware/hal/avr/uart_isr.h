// The transmit ring's size, which the UDRE interrupt (uart_isr.S) and uart.cpp share: a
// power of two (the indices wrap by a mask). The buffer absorbs bursts of samples that come
// closer than the line can carry: RAW + ATTITUDE are 72 bytes a sample.
#pragma once

#if defined(__AVR_ATmega2560__)
#define FX_UART_TX_SIZE 1024
#else
#define FX_UART_TX_SIZE 256  // the Uno's 2 KB: the stack needs the rest
#endif
