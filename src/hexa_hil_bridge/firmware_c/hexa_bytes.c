#include "hexa_bytes.h"

void hexa_bytes_to_codec(uint8_t *dst, const hexa_octet_t *src, size_t n)
{
    size_t i;

    for (i = 0; i < n; i++) {
        dst[i] = (uint8_t)(src[i] & 0xFFu);
    }
}

void hexa_bytes_from_codec(hexa_octet_t *dst, const uint8_t *src, size_t n)
{
    size_t i;

    for (i = 0; i < n; i++) {
        dst[i] = HEXA_OCTET(src[i]);
    }
}

static uint16_t crc8_update(uint16_t crc, uint16_t octet)
{
    int bit;

    crc = (uint16_t)((crc ^ (octet & 0xFFu)) & 0xFFu);
    for (bit = 0; bit < 8; bit++) {
        if ((crc & 0x80u) != 0u) {
            crc = (uint16_t)(((crc << 1) ^ 0x2Fu) & 0xFFu);
        } else {
            crc = (uint16_t)((crc << 1) & 0xFFu);
        }
    }
    return crc;
}

uint16_t hexa_crc8(const hexa_octet_t *data, size_t n)
{
    uint16_t crc = 0xFFu;
    size_t i;

    for (i = 0; i < n; i++) {
        crc = crc8_update(crc, data[i]);
    }
    return (uint16_t)(crc ^ 0xFFu);
}

uint16_t hexa_frame_crc(uint32_t id, const hexa_octet_t *frame, size_t len)
{
    uint16_t crc = 0xFFu;
    size_t i;

    crc = crc8_update(crc, (uint16_t)(id & 0xFFu));
    crc = crc8_update(crc, (uint16_t)((id >> 8) & 0xFFu));
    for (i = 1; i < len; i++) {
        crc = crc8_update(crc, frame[i]);
    }
    return (uint16_t)(crc ^ 0xFFu);
}
