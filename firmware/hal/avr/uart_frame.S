; bool fx_uart_frame(const uint8_t* payload, uint8_t n) (uart.h, uart_write_frame): one
; frame of the binary stream (core/frame.h: COBS(payload || crc16_le) || 0x00) queued in the
; transmit ring (uart.cpp) in one walk of the payload: each byte goes through the CRC
; (core/crc16.cpp's byte-wise reduction, 16 cycles) and COBS (frame.cpp's finish(): a zero
; becomes the distance to the next) straight into the ring. FrameBuilder::finish() and
; uart_write() walked it three times (the CRC, COBS in place, the copy): ~50 cycles a byte
; on the Uno, here ~24. All n + 4 bytes or none (false: no room; a frame is never cut).
; n <= kMaxPayload (96): one COBS block, no 0xFF codes.
;
; The CRC, x = hi ^ byte, y = x ^ (x >> 4):
;   hi' = lo ^ (y << 4) ^ (y >> 3),  lo' = (y << 5) ^ y   (8-bit shifts)

#include <avr/io.h>
#include "hal/avr/uart_isr.h"

#define B r18     /* the byte */
#define CODE r20  /* COBS: 1 + the non-zero bytes since the code's slot (Y) */
#define PHASE r21 /* 0: the payload; 1: its CRC and the delimiter */
#define N r22     /* bytes left in this phase */
#define T r23
#define LO r24    /* the CRC */
#define HI r25

; B into the ring's next slot, Z. The ring is one 256-byte page (uart_isr.h): the slot's
; address is its index in r30, which wraps by itself.
.macro PUT
  st    Z, B
  inc   r30
.endm

.global fx_uart_frame
.type fx_uart_frame, @function
fx_uart_frame:
  push  r28
  push  r29
  movw  r26, r24                ; X: the payload
  ; room: n + 4 bytes (the code, n + 2, the delimiter) of the free size - 1 - used
  in    r0, _SFR_IO_ADDR(SREG)
  cli
  lds   r30, fx_uart_tx_tail
  out   _SFR_IO_ADDR(SREG), r0
  lds   r28, fx_uart_tx_head
  mov   T, r30
  sub   T, r28                  ; tail - head - 1 = the free bytes (mod 256)
  dec   T
  mov   r24, N
  subi  r24, -4
  cp    T, r24
  brlo  .Lfull
  ldi   r29, hi8(FX_UART_TX_AT) ; Y: the first code's slot
  movw  r30, r28
  inc   r30                     ; Z: the first data slot
  ldi   CODE, 1
  ldi   PHASE, 0
  ldi   LO, 0xFF                ; kCrc16Init
  ldi   HI, 0xFF
.Lbyte:
  ld    B, X+
  eor   HI, B                   ; x
  mov   T, HI
  swap  T
  andi  T, 0x0F
  eor   HI, T                   ; y
  mov   T, HI
  swap  T
  andi  T, 0xF0                 ; y << 4
  eor   LO, T
  lsl   T                       ; y << 5
  eor   T, HI
  lsr   HI
  lsr   HI
  lsr   HI
  eor   HI, LO                  ; hi'
  mov   LO, T                   ; lo'
  tst   B
  breq  .Lzero                  ; (out of line: the usual byte falls through)
3:
  PUT
  inc   CODE
  dec   N
  brne  .Lbyte
  tst   PHASE
  brne  .Lend
  ; the CRC, little-endian, and the delimiter through the same steps, from the stack (their
  ; own CRC is not used): the delimiter is a zero, so its step writes the last code
  push  r1
  push  HI
  push  LO
  in    r26, _SFR_IO_ADDR(SPL)
  in    r27, _SFR_IO_ADDR(SPH)
  adiw  r26, 1
  ldi   N, 3
  inc   PHASE
  rjmp  .Lbyte
.Lzero:
  st    Y, CODE                 ; a zero: its slot takes the next code
  movw  r28, r30
  ldi   CODE, 0
  rjmp  3b
.Lfull:
  ldi   r24, 0
  rjmp  .Lret
.Lend:
  pop   r0
  pop   r0
  pop   r0
  in    r0, _SFR_IO_ADDR(SREG)
  cli
  sts   fx_uart_tx_head, r30    ; Z, after the delimiter
  ; The interrupt is off when the ring was empty (uart_isr.S): with the transmitter idle,
  ; the frame's first byte goes out from here, not through one more interrupt.
  lds   r24, _SFR_MEM_ADDR(UCSR0B)
  sbrc  r24, UDRIE0
  rjmp  4f
  lds   r25, _SFR_MEM_ADDR(UCSR0A)
  sbrs  r25, UDRE0
  rjmp  5f
  lds   r30, fx_uart_tx_tail
  ld    r25, Z+
  sts   _SFR_MEM_ADDR(UDR0), r25
  sts   fx_uart_tx_tail, r30
5:
  ori   r24, _BV(UDRIE0)
  sts   _SFR_MEM_ADDR(UCSR0B), r24
4:
  out   _SFR_IO_ADDR(SREG), r0
  ldi   r24, 1
.Lret:
  pop   r29
  pop   r28
  ret
.size fx_uart_frame, . - fx_uart_frame
