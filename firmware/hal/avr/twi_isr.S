; The TWI interrupt (ATmega328P datasheet 22.6-22.7, status codes Tables 22-3 and 22-4; the
; same on the ATmega2560, chapter 24). The states of a transfer that only move it on are
; handled here: START and repeated START (send SLA+R/W), SLA+W or a data byte acknowledged
; (send the next register byte, or turn to reading with a repeated START), SLA+R
; acknowledged (ACK all but the last byte), a data byte received and acknowledged (store
; it). Every other status (the last byte, NACKs, errors, the end of a write) goes to
; fx_twi_event (twi.cpp), the C state machine that ends a transfer, called with the
; registers a C function may clobber saved. So a 14-byte burst read costs one C interrupt
; instead of nineteen.
;
; A received byte, ~13 of the 18 interrupts of a sample's read, comes first and changes no
; flag: TWSR compared by cpse (TWPS is 0, twi.cpp, so TWSR is the status), the pointer in
; GPIOR1/GPIOR2 (twi_isr.h), the last byte found by cpse against its address's low byte.
; So SREG is not saved, three registers are, and the byte costs 36 cycles from the vector's
; jump to reti (was 55). The other states save SREG and compare as usual.

#include <avr/io.h>
#include "hal/avr/twi_isr.h"

#define RUN (_BV(TWINT) | _BV(TWEN) | _BV(TWIE))
#define X fx_twi_xfer

.global TWI_vect
.type TWI_vect, @function
TWI_vect:
  push  r24
  push  r30
  lds   r24, _SFR_MEM_ADDR(TWSR)
  ldi   r30, 0x50               ; TW_MR_DATA_ACK
  cpse  r24, r30
  rjmp  .Lother
                                ; *p++ = TWDR; NACK the next byte if it is the last
  push  r31
  in    r30, _SFR_IO_ADDR(GPIOR1)
  in    r31, _SFR_IO_ADDR(GPIOR2)
  lds   r24, _SFR_MEM_ADDR(TWDR)
  st    Z+, r24
  out   _SFR_IO_ADDR(GPIOR1), r30
  out   _SFR_IO_ADDR(GPIOR2), r31
  lds   r31, X + TWI_X_LAST
  ldi   r24, RUN
  cpse  r30, r31                ; (a read is at most 255 bytes: the low byte tells)
  ldi   r24, RUN | _BV(TWEA)
  sts   _SFR_MEM_ADDR(TWCR), r24
  pop   r31
  pop   r30
  pop   r24
  reti

.Lother:                        ; the rarer states: SREG saved (through r30)
  in    r30, _SFR_IO_ADDR(SREG)
  push  r30
  cpi   r24, 0x08               ; TW_START
  breq  .Lsla
  cpi   r24, 0x10               ; TW_REP_START
  breq  .Lsla
  cpi   r24, 0x18               ; TW_MT_SLA_ACK
  breq  .Ltx
  cpi   r24, 0x28               ; TW_MT_DATA_ACK
  breq  .Ltx
  cpi   r24, 0x40               ; TW_MR_SLA_ACK
  breq  .Lmr_sla
  rjmp  .Lslow

.Lsla:                          ; SLA+W first; after the register byte(s) SLA+R
  lds   r24, X + TWI_X_SLA
  sts   _SFR_MEM_ADDR(TWDR), r24
  ldi   r24, RUN
  rjmp  .Lset

.Lmr_sla:                       ; ACK every byte but the last, so the slave lets go of SDA
  in    r30, _SFR_IO_ADDR(GPIOR1)
  lds   r24, X + TWI_X_LAST
  cp    r30, r24
  ldi   r24, RUN | _BV(TWEA)    ; (ldi leaves the flags alone)
  brne  .Lset
  ldi   r24, RUN
.Lset:
  sts   _SFR_MEM_ADDR(TWCR), r24
.Lout:
  pop   r30
  out   _SFR_IO_ADDR(SREG), r30
  pop   r30
  pop   r24
  reti

.Ltx:                           ; the next register byte, or the turn to reading
  push  r25
  push  r31
  lds   r24, X + TWI_X_INDEX
  lds   r25, X + TWI_X_NTX
  cp    r24, r25
  brsh  1f
  lds   r30, X + TWI_X_TX
  lds   r31, X + TWI_X_TX + 1
  add   r30, r24
  brcc  2f
  inc   r31                     ; (r1 need not be 0 here: no adc with it)
2:
  ld    r25, Z
  sts   _SFR_MEM_ADDR(TWDR), r25
  inc   r24
  sts   X + TWI_X_INDEX, r24
  ldi   r24, RUN
  rjmp  .Lset3
1:
  lds   r24, X + TWI_X_NRX
  tst   r24
  breq  3f                      ; a write has ended: the C finishes it
  lds   r24, X + TWI_X_SLA
  ori   r24, 1                  ; TW_READ
  sts   X + TWI_X_SLA, r24
  ldi   r24, RUN | _BV(TWSTA)   ; repeated START
.Lset3:                         ; (r25, r31 saved)
  sts   _SFR_MEM_ADDR(TWCR), r24
  pop   r31
  pop   r25
  rjmp  .Lout
3:
  pop   r31
  pop   r25

.Lslow:                         ; fx_twi_event(), an ordinary C function: the registers
  push  r0                      ; it may clobber are saved around the call (r24 and r30
  push  r1                      ; already are)
  push  r18
  push  r19
  push  r20
  push  r21
  push  r22
  push  r23
  push  r25
  push  r26
  push  r27
  push  r31
  clr   r1
  call  fx_twi_event
  pop   r31
  pop   r27
  pop   r26
  pop   r25
  pop   r23
  pop   r22
  pop   r21
  pop   r20
  pop   r19
  pop   r18
  pop   r1
  pop   r0
  rjmp  .Lout

.size TWI_vect, .-TWI_vect
