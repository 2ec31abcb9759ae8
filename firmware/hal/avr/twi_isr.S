; The TWI interrupt. Its one frequent event, a data byte received and acknowledged
; (status 0x50, TW_MR_DATA_ACK: all but the last byte of a burst read), is handled here
; with five registers saved; every other status goes on to fx_twi_isr_slow (twi.cpp), the
; C state machine, with the registers and SREG as they were at the interrupt. Per byte
; this is about 60 cycles against about 120 for the C handler's prologue, switch and
; epilogue, and a 14-byte burst has 13 such bytes.
;
;   rx[index++] = TWDR;
;   TWCR = index + 1 < nrx ? TWINT | TWEN | TWIE | TWEA : TWINT | TWEN | TWIE;

#include <avr/io.h>
#include "hal/avr/twi_isr.h"

#define TW_MR_DATA_ACK 0x50
#define RUN (_BV(TWINT) | _BV(TWEN) | _BV(TWIE))

.global TWI_vect
.type TWI_vect, @function
TWI_vect:
  push  r24
  in    r24, _SFR_IO_ADDR(SREG)
  push  r24
  lds   r24, _SFR_MEM_ADDR(TWSR)
  andi  r24, 0xF8
  cpi   r24, TW_MR_DATA_ACK
  brne  .Lslow
  push  r25
  push  r30
  push  r31
  lds   r30, fx_twi_xfer + TWI_X_RX
  lds   r31, fx_twi_xfer + TWI_X_RX + 1
  lds   r24, fx_twi_xfer + TWI_X_INDEX
  add   r30, r24
  brcc  1f
  inc   r31                     ; (r1 need not be 0 here: no adc with it)
1:
  lds   r25, _SFR_MEM_ADDR(TWDR)
  st    Z, r25
  inc   r24
  sts   fx_twi_xfer + TWI_X_INDEX, r24
  inc   r24                     ; index + 1
  lds   r25, fx_twi_xfer + TWI_X_NRX
  cp    r24, r25
  ldi   r24, RUN | _BV(TWEA)    ; (ldi leaves the flags alone)
  brlo  2f
  ldi   r24, RUN                ; the next byte is the last: NACK it
2:
  sts   _SFR_MEM_ADDR(TWCR), r24
  pop   r31
  pop   r30
  pop   r25
  pop   r24
  out   _SFR_IO_ADDR(SREG), r24
  pop   r24
  reti
.Lslow:
  pop   r24
  out   _SFR_IO_ADDR(SREG), r24
  pop   r24
  jmp   fx_twi_isr_slow
.size TWI_vect, .-TWI_vect
