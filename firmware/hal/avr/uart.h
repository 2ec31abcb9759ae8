// Interrupt-driven USART0 with ring buffers. 8N1, double speed (U2X).
#pragma once
#include <stdint.h>

#include "uart_isr.h"

namespace fx {
namespace hal {

constexpr uint16_t kUartTxBuffer = FX_UART_TX_SIZE;  // one page of RAM (uart_isr.h)
constexpr uint8_t kUartRxBuffer = 128;               // a power of two: its index wraps by a mask

void uart_init(uint32_t baud);
// Queues all n bytes or none (a frame is never cut); false when there is no room.
bool uart_write(const uint8_t* data, uint16_t n);
// Queues the frame of an n-byte payload (n <= kMaxPayload, core/frame.h), CRC and COBS
// computed on the way into the ring (uart_frame.S), all n + 4 bytes or none; false when
// there is no room.
extern "C" bool fx_uart_frame(const uint8_t* payload, uint8_t n);
inline bool uart_write_frame(const uint8_t* payload, uint8_t n) { return fx_uart_frame(payload, n); }
uint16_t uart_tx_free();
bool uart_rx_available();
// Next received byte, or -1.
int16_t uart_read();
// Drops the received bytes equal to c at the head of the buffer (padding a host sends to
// pace itself); returns whether a byte is left.
bool uart_rx_skip(uint8_t c);
// Bytes lost because the receive buffer was full.
uint16_t uart_rx_overflows();

}  // namespace hal
}  // namespace fx
