; The USART's data-register-empty interrupt (ATmega328P datasheet 20.6.3 and 20.11; the
; same USART0 on the ATmega2560, 22.6.3): the transmit ring's next byte (uart.cpp) into UDR0,
; or, with the ring empty, the interrupt off. Three registers saved: ~46 cycles a byte on the
; Uno, where avr-gcc's ISR took ~60 (r0, r1 and four registers); one comes every 87 us at
; 115200 baud, ~7 a sample at 1 kHz.
;
; The ring: fx_uart_tx[FX_UART_TX_SIZE], fx_uart_tx_head (written by the main loop, with
; interrupts off) and fx_uart_tx_tail (written here only); a byte index where the ring has
; 256 bytes (the Uno), a 16-bit one above.

#include <avr/io.h>
#include "hal/avr/board.h"
#include "hal/avr/uart_isr.h"

.global FX_UART_UDRE_VECT
.type FX_UART_UDRE_VECT, @function
FX_UART_UDRE_VECT:
  push  r24
  in    r24, _SFR_IO_ADDR(SREG)
  push  r24
  push  r30
  push  r31
#if FX_UART_TX_SIZE == 256
  lds   r30, fx_uart_tx_tail
  lds   r24, fx_uart_tx_head
  cp    r30, r24
  breq  .Lempty
  mov   r24, r30                ; tail
  ldi   r31, 0
  subi  r30, lo8(-(fx_uart_tx))
  sbci  r31, hi8(-(fx_uart_tx))
  ld    r31, Z
  sts   _SFR_MEM_ADDR(UDR0), r31
  inc   r24                     ; (tail + 1) & 0xFF
  sts   fx_uart_tx_tail, r24
#else
  push  r25
  lds   r30, fx_uart_tx_tail
  lds   r31, fx_uart_tx_tail + 1
  lds   r24, fx_uart_tx_head
  lds   r25, fx_uart_tx_head + 1
  cp    r30, r24
  cpc   r31, r25
  breq  .Lempty_wide
  movw  r24, r30                ; tail
  subi  r30, lo8(-(fx_uart_tx))
  sbci  r31, hi8(-(fx_uart_tx))
  ld    r31, Z
  sts   _SFR_MEM_ADDR(UDR0), r31
  adiw  r24, 1
  andi  r25, hi8(FX_UART_TX_SIZE - 1)   ; (tail + 1) & (size - 1): the low byte keeps all
  sts   fx_uart_tx_tail + 1, r25
  sts   fx_uart_tx_tail, r24
.Ldone_wide:
  pop   r25
#endif
.Ldone:
  pop   r31
  pop   r30
  pop   r24
  out   _SFR_IO_ADDR(SREG), r24
  pop   r24
  reti

#if FX_UART_TX_SIZE == 256
.Lempty:                        ; nothing left: stop the interrupt
  lds   r30, _SFR_MEM_ADDR(UCSR0B)
  andi  r30, ~_BV(UDRIE0)
  sts   _SFR_MEM_ADDR(UCSR0B), r30
  rjmp  .Ldone
#else
.Lempty_wide:
  lds   r30, _SFR_MEM_ADDR(UCSR0B)
  andi  r30, ~_BV(UDRIE0)
  sts   _SFR_MEM_ADDR(UCSR0B), r30
  rjmp  .Ldone_wide
#endif
.size FX_UART_UDRE_VECT, . - FX_UART_UDRE_VECT
