; The USART's data-register-empty interrupt (ATmega328P datasheet 20.6.3 and 20.11; the
; same USART0 on the ATmega2560, 22.6.3): the transmit ring's next byte (uart.cpp) into UDR0,
; and with the ring's last byte the interrupt off, so that no interrupt comes for an empty
; ring (it is on only while the ring holds bytes: uart.cpp and uart_frame.S turn it on with
; the bytes they queue). One comes every 87 us at 115200 baud, ~8 a sample at 1 kHz.
;
; The ring: fx_uart_tx_head (written by the main loop, with interrupts off) and
; fx_uart_tx_tail (written here only). The ring is RAM's top page (uart_isr.h) and the
; indices are bytes: a slot's address is (page, index), so no addition, no flag changed
; and SREG not saved: 30 cycles from the vector's jump to reti (was 39; on the Mega, whose
; 1 KB ring took 16-bit indices, ~50).

#include <avr/io.h>
#include "hal/avr/board.h"
#include "hal/avr/uart_isr.h"

; The ring's bytes, which no section holds, for the size report (tools/avr_size.py)
.global fx_ram_top_reserved
.set fx_ram_top_reserved, FX_UART_TX_SIZE

.global FX_UART_UDRE_VECT
.type FX_UART_UDRE_VECT, @function
FX_UART_UDRE_VECT:
  push  r24
  push  r30
  push  r31
  lds   r30, fx_uart_tx_tail
  ldi   r31, hi8(FX_UART_TX_AT)
  ld    r24, Z+                 ; (r30 wraps by itself: (tail + 1) & 0xFF)
  sts   _SFR_MEM_ADDR(UDR0), r24
  sts   fx_uart_tx_tail, r30
  lds   r24, fx_uart_tx_head
  cpse  r30, r24
  rjmp  .Ldone
  in    r31, _SFR_IO_ADDR(SREG) ; the last byte: the interrupt off
  lds   r24, _SFR_MEM_ADDR(UCSR0B)
  andi  r24, ~_BV(UDRIE0)
  sts   _SFR_MEM_ADDR(UCSR0B), r24
  out   _SFR_IO_ADDR(SREG), r31
.Ldone:
  pop   r31
  pop   r30
  pop   r24
  reti
.size FX_UART_UDRE_VECT, . - FX_UART_UDRE_VECT
