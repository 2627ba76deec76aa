"""A script in the style of Galil's gclib Python example, unchanged but for the import.

With Galil's library installed the first line reads ``import gclib``; here it reads
``from drivers.galil import gclib``. Run as ``python example.py ADDRESS``.
"""

import sys

from drivers.galil import gclib


def main():
    g = gclib.py()  # make an instance of the gclib python class
    try:
        print('gclib version:', g.GVersion())
        g.GOpen(sys.argv[1] + ' --direct -s ALL')
        print(g.GInfo())

        # Basic commands
        print('Serial number:', g.GCommand('MG _BN'))
        print('Revision:', g.GCommand('\x12\x16'))

        # Errors: a ? raises, TC1 says why
        try:
            g.GCommand('BADCOMMAND')
        except gclib.GclibError as e:
            print('Error:', e)
            print('TC1:', g.GCommand('TC1'))

        # Motion
        g.GCommand('ST')
        g.GCommand('SH A')
        g.GCommand('SPA=20000;ACA=256000;DCA=256000')
        g.GCommand('PR 4000')
        g.GCommand('BG A')
        g.GMotionComplete('A')
        print('Position after PR 4000:', g.GCommand('RP A'))

        # Programs
        program = '#A\rMG "Hello from a program"\rvalue=42\rEN\r'
        g.GProgramDownload(program, '')
        print('Program:', g.GProgramUpload().splitlines())
        g.GCommand('XQ #A')
        g.GSleep(200)
        print('Message:', g.GMessage().strip())
        print('Variable:', g.GCommand('MG value'))

        # Arrays
        g.GCommand('DA *[]')
        g.GCommand('DM array[8]')
        g.GArrayDownload('array', 0, 7, [1, 2, 3.5, 4, 5, 6, 7, 8])
        print('Array:', g.GArrayUpload('array', 0, 7))
        try:
            g.GArrayUpload('nosuch', 0, 3)
        except gclib.GclibError as e:
            print('Array error:', e)

        # Data record
        record = g.GRecord(0)
        print('Record RP A:', record.axes['A'].reference_position)

        # Timeouts
        g.GTimeout(1000)
        print('Timeout:', g.timeout)
        g.GTimeout(-1)
        print('Timeout restored:', g.timeout)
    except gclib.GclibError as e:
        print('Unexpected GclibError:', e)
        return 1
    finally:
        g.GClose()
    print('done')
    return 0


if __name__ == '__main__':
    sys.exit(main())
