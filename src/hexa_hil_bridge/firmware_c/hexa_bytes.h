/* Byte layer: frame payloads as octets, one per array element (low 8 bits).
 *
 * On a host uint_least8_t is uint8_t; on the TI C28x (CHAR_BIT 16) it is a 16-bit unsigned
 * char and every element still carries one octet. Everything here masks to 8 bits, so the
 * firmware never relies on 8-bit storage. The cantools codec works on uint8_t buffers; the
 * copy functions are the single place where the two meet. */
#ifndef HEXA_BYTES_H
#define HEXA_BYTES_H

#include <stddef.h>
#include <stdint.h>

typedef uint_least8_t hexa_octet_t;

#define HEXA_OCTET(x) ((hexa_octet_t)((unsigned)(x) & 0xFFu))

/* Octets -> the codec's buffer, and back (n octets). */
void hexa_bytes_to_codec(uint8_t *dst, const hexa_octet_t *src, size_t n);
void hexa_bytes_from_codec(hexa_octet_t *dst, const uint8_t *src, size_t n);

/* CRC-8/AUTOSAR (poly 0x2F, init 0xFF, xorout 0xFF) of a host frame: over the id's two bytes
 * (little-endian), then octets 1..len-1 of the frame. */
uint16_t hexa_frame_crc(uint32_t id, const hexa_octet_t *frame, size_t len);

/* Plain CRC-8/AUTOSAR of n octets (check value: "123456789" -> 0xDF). */
uint16_t hexa_crc8(const hexa_octet_t *data, size_t n);

#endif
