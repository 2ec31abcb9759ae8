#include "uart.h"

#include <avr/interrupt.h>
#include <avr/io.h>

#include "board.h"
#include "clock.h"

// The transmit ring, which the UDRE interrupt (uart_isr.S) empties, hence C linkage: RAM's
// top page (uart_isr.h). Its indices are bytes, which wrap by themselves, so the UDRE
// interrupt, once a byte at 11.5 kB/s, does no 16-bit arithmetic.
static_assert(fx::hal::kUartTxBuffer == 256, "the transmit ring is one page");
extern "C" {
#define g_tx (reinterpret_cast<uint8_t*>(FX_UART_TX_AT))
volatile uint8_t fx_uart_tx_head = 0;  // written by the main loop
volatile uint8_t fx_uart_tx_tail = 0;  // written by the UDRE ISR
}
#define g_tx_head fx_uart_tx_head
#define g_tx_tail fx_uart_tx_tail

namespace {
uint8_t g_rx[fx::hal::kUartRxBuffer];
volatile uint8_t g_rx_head = 0;
volatile uint8_t g_rx_tail = 0;
volatile uint16_t g_rx_overflows = 0;
constexpr uint8_t kRxMask = fx::hal::kUartRxBuffer - 1;
}  // namespace

// FX_UART_UDRE_VECT, the interrupt that sends the ring's bytes, is in uart_isr.S.

ISR(FX_UART_RX_VECT) {
  const uint8_t status = UCSR0A;
  const uint8_t b = UDR0;
  if (status & (_BV(FE0) | _BV(DOR0))) return;  // framing error or hardware overrun
  const uint8_t next = (g_rx_head + 1) & kRxMask;
  if (next == g_rx_tail) {
    g_rx_overflows = g_rx_overflows + 1;
    return;
  }
  g_rx[g_rx_head] = b;
  g_rx_head = next;
  fx::hal::wake_main();
}

namespace fx {
namespace hal {

void uart_init(uint32_t baud) {
  // Double speed: UBRR = F_CPU / (8 baud) - 1, rounded (ATmega328P datasheet 20.3.1).
  const uint16_t ubrr = static_cast<uint16_t>((F_CPU + 4UL * baud) / (8UL * baud) - 1);
  UCSR0A = _BV(U2X0);  // before UBRR: simavr derives its byte time when UBRR is written
  UBRR0 = ubrr;
  UCSR0C = _BV(UCSZ01) | _BV(UCSZ00);  // 8N1
  UCSR0B = _BV(RXEN0) | _BV(TXEN0) | _BV(RXCIE0);
}

uint16_t uart_tx_free() {
  const uint8_t sreg = SREG;
  cli();
  const uint8_t used = static_cast<uint8_t>(g_tx_head - g_tx_tail);
  SREG = sreg;
  return kUartTxBuffer - 1 - used;
}

bool uart_write(const uint8_t* data, uint16_t n) {
  if (uart_tx_free() < n) return false;
  if (n == 0) return true;  // (the interrupt is on only while the ring holds bytes)
  const uint8_t head = g_tx_head;
  uint8_t i = head;
  for (const uint8_t* const end = data + n; data != end;) g_tx[i++] = *data++;
  const uint8_t sreg = SREG;
  cli();
  g_tx_head = static_cast<uint8_t>(head + n);
  UCSR0B |= _BV(UDRIE0);
  SREG = sreg;
  return true;
}

bool uart_rx_available() { return g_rx_tail != g_rx_head; }

bool uart_rx_skip(uint8_t c) {
  uint8_t tail = g_rx_tail;
  while (tail != g_rx_head && g_rx[tail] == c) tail = (tail + 1) & kRxMask;
  g_rx_tail = tail;
  return tail != g_rx_head;
}

int16_t uart_read() {
  const uint8_t tail = g_rx_tail;
  if (tail == g_rx_head) return -1;
  const uint8_t b = g_rx[tail];
  g_rx_tail = (tail + 1) & kRxMask;
  return b;
}

uint16_t uart_rx_overflows() {
  const uint8_t sreg = SREG;
  cli();
  const uint16_t n = g_rx_overflows;
  SREG = sreg;
  return n;
}

}  // namespace hal
}  // namespace fx
