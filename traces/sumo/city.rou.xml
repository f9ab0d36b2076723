<?xml version="1.0" encoding="UTF-8"?>

<!-- generated on 2026-12-17 04:43:07.183341 by Eclipse SUMO randomTrips.py v1.28.0
<configuration>
    <net-file value="city.net.xml"/>
    <output-trip-file value="city.trips.xml"/>
    <route-file value="city.rou.xml"/>
    <prefix value="f"/>
    <fringe-factor value="max"/>
    <seed value="16"/>
    <min-distance value="500.0"/>
    <end value="900.0"/>
    <period value="0.35"/>
    <flows value="200"/>
    <poisson value="True"/>
</configuration>
-->

<!-- generated on 2026-12-17T04:43:07.173033+00:00 by Eclipse SUMO duarouter 1.28.0
<duarouterConfiguration xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance" xsi:noNamespaceSchemaLocation="http://sumo.dlr.de/xsd/duarouterConfiguration.xsd">

    <input>
        <net-file value="city.net.xml"/>
        <route-files value="city.trips.xml"/>
    </input>

    <output>
        <output-file value="city.rou.xml"/>
        <alternatives-output value="NUL"/>
    </output>

    <processing>
        <keep-flows value="true"/>
    </processing>

    <report>
        <no-warnings value="true"/>
        <ignore-errors value="true"/>
        <no-step-log value="true"/>
    </report>

</duarouterConfiguration>
-->

<routes xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance" xsi:noNamespaceSchemaLocation="http://sumo.dlr.de/xsd/routes_file.xsd">
    <flow id="f0" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="left2A2 A2B2 B2C2 C2C1 C1C0 C0bottom2"/>
    </flow>
    <flow id="f1" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="left3A3 A3B3 B3C3 C3D3 D3E3 E3E2 E2E1 E1E0 E0bottom4"/>
    </flow>
    <flow id="f10" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="left0A0 A0A1 A1B1 B1C1 C1D1 D1E1 E1right1"/>
    </flow>
    <flow id="f100" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="left3A3 A3A2 A2A1 A1A0 A0left0"/>
    </flow>
    <flow id="f101" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="right2E2 E2D2 D2D3 D3D4 D4C4 C4B4 B4A4 A4left4"/>
    </flow>
    <flow id="f102" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="left1A1 A1B1 B1C1 C1D1 D1E1 E1E2 E2E3 E3E4 E4top4"/>
    </flow>
    <flow id="f103" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="left3A3 A3A2 A2A1 A1A0 A0B0 B0C0 C0D0 D0E0 E0right0"/>
    </flow>
    <flow id="f104" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="bottom1B0 B0B1 B1B2 B2C2 C2D2 D2E2 E2right2"/>
    </flow>
    <flow id="f105" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="top2C4 C4B4 B4A4 A4left4"/>
    </flow>
    <flow id="f106" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="left1A1 A1B1 B1C1 C1D1 D1E1 E1E0 E0bottom4"/>
    </flow>
    <flow id="f107" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="top4E4 E4E3 E3E2 E2E1 E1right1"/>
    </flow>
    <flow id="f108" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="top4E4 E4D4 D4C4 C4B4 B4top1"/>
    </flow>
    <flow id="f109" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="top4E4 E4E3 E3D3 D3C3 C3C2 C2C1 C1C0 C0bottom2"/>
    </flow>
    <flow id="f11" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="left1A1 A1B1 B1B2 B2B3 B3B4 B4top1"/>
    </flow>
    <flow id="f110" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="bottom0A0 A0A1 A1A2 A2left2"/>
    </flow>
    <flow id="f111" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="bottom1B0 B0B1 B1B2 B2B3 B3B4 B4top1"/>
    </flow>
    <flow id="f112" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="top0A4 A4A3 A3A2 A2A1 A1A0 A0B0 B0C0 C0D0 D0E0 E0right0"/>
    </flow>
    <flow id="f113" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="top1B4 B4C4 C4D4 D4E4 E4top4"/>
    </flow>
    <flow id="f114" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="top1B4 B4B3 B3B2 B2B1 B1C1 C1D1 D1E1 E1right1"/>
    </flow>
    <flow id="f115" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="top0A4 A4A3 A3A2 A2left2"/>
    </flow>
    <flow id="f116" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="bottom1B0 B0C0 C0D0 D0E0 E0right0"/>
    </flow>
    <flow id="f117" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="left4A4 A4B4 B4B3 B3B2 B2B1 B1B0 B0bottom1"/>
    </flow>
    <flow id="f118" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="left0A0 A0B0 B0B1 B1B2 B2B3 B3B4 B4top1"/>
    </flow>
    <flow id="f119" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="bottom2C0 C0B0 B0B1 B1B2 B2B3 B3B4 B4top1"/>
    </flow>
    <flow id="f12" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="top4E4 E4E3 E3E2 E2right2"/>
    </flow>
    <flow id="f120" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="left4A4 A4B4 B4C4 C4D4 D4E4 E4right4"/>
    </flow>
    <flow id="f121" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="right2E2 E2D2 D2C2 C2B2 B2A2 A2A3 A3A4 A4top0"/>
    </flow>
    <flow id="f122" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="bottom4E0 E0E1 E1E2 E2D2 D2C2 C2B2 B2A2 A2left2"/>
    </flow>
    <flow id="f123" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="left2A2 A2B2 B2C2 C2D2 D2E2 E2E3 E3E4 E4top4"/>
    </flow>
    <flow id="f124" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="top4E4 E4E3 E3E2 E2E1 E1D1 D1C1 C1B1 B1A1 A1left1"/>
    </flow>
    <flow id="f125" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="top3D4 D4D3 D3D2 D2D1 D1E1 E1right1"/>
    </flow>
    <flow id="f126" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="right2E2 E2E1 E1E0 E0D0 D0C0 C0B0 B0A0 A0left0"/>
    </flow>
    <flow id="f127" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="left0A0 A0A1 A1A2 A2A3 A3A4 A4B4 B4C4 C4D4 D4E4 E4right4"/>
    </flow>
    <flow id="f128" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="left1A1 A1B1 B1C1 C1D1 D1E1 E1right1"/>
    </flow>
    <flow id="f129" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="top0A4 A4B4 B4B3 B3B2 B2B1 B1B0 B0bottom1"/>
    </flow>
    <flow id="f13" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="bottom4E0 E0E1 E1E2 E2D2 D2C2 C2B2 B2A2 A2left2"/>
    </flow>
    <flow id="f130" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="left1A1 A1B1 B1C1 C1C0 C0bottom2"/>
    </flow>
    <flow id="f131" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="right0E0 E0D0 D0C0 C0B0 B0A0 A0bottom0"/>
    </flow>
    <flow id="f132" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="bottom0A0 A0A1 A1A2 A2A3 A3B3 B3C3 C3D3 D3E3 E3E4 E4top4"/>
    </flow>
    <flow id="f133" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="right1E1 E1D1 D1C1 C1C2 C2C3 C3C4 C4top2"/>
    </flow>
    <flow id="f134" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="right3E3 E3D3 D3C3 C3C4 C4top2"/>
    </flow>
    <flow id="f135" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="top4E4 E4E3 E3D3 D3C3 C3C2 C2C1 C1C0 C0bottom2"/>
    </flow>
    <flow id="f136" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="bottom2C0 C0C1 C1C2 C2D2 D2E2 E2right2"/>
    </flow>
    <flow id="f137" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="left1A1 A1B1 B1B2 B2B3 B3B4 B4top1"/>
    </flow>
    <flow id="f138" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="bottom4E0 E0D0 D0C0 C0B0 B0B1 B1B2 B2B3 B3B4 B4top1"/>
    </flow>
    <flow id="f139" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="bottom0A0 A0A1 A1A2 A2A3 A3A4 A4B4 B4C4 C4D4 D4E4 E4right4"/>
    </flow>
    <flow id="f14" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="left1A1 A1B1 B1C1 C1C0 C0bottom2"/>
    </flow>
    <flow id="f140" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="top2C4 C4C3 C3C2 C2D2 D2E2 E2right2"/>
    </flow>
    <flow id="f141" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="bottom4E0 E0D0 D0D1 D1D2 D2D3 D3D4 D4top3"/>
    </flow>
    <flow id="f142" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="bottom4E0 E0E1 E1E2 E2E3 E3right3"/>
    </flow>
    <flow id="f143" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="right2E2 E2D2 D2D1 D1D0 D0bottom3"/>
    </flow>
    <flow id="f144" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="top2C4 C4C3 C3B3 B3A3 A3left3"/>
    </flow>
    <flow id="f145" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="bottom4E0 E0E1 E1E2 E2E3 E3E4 E4right4"/>
    </flow>
    <flow id="f146" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="left0A0 A0B0 B0C0 C0bottom2"/>
    </flow>
    <flow id="f147" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="top3D4 D4D3 D3D2 D2D1 D1D0 D0E0 E0right0"/>
    </flow>
    <flow id="f148" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="left1A1 A1A2 A2A3 A3A4 A4top0"/>
    </flow>
    <flow id="f149" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="bottom4E0 E0D0 D0C0 C0B0 B0A0 A0bottom0"/>
    </flow>
    <flow id="f15" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="bottom1B0 B0C0 C0D0 D0E0 E0bottom4"/>
    </flow>
    <flow id="f150" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="right0E0 E0D0 D0C0 C0C1 C1B1 B1A1 A1left1"/>
    </flow>
    <flow id="f151" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="left0A0 A0A1 A1A2 A2B2 B2C2 C2D2 D2E2 E2right2"/>
    </flow>
    <flow id="f152" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="bottom2C0 C0B0 B0A0 A0left0"/>
    </flow>
    <flow id="f153" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="bottom1B0 B0B1 B1C1 C1D1 D1D2 D2D3 D3D4 D4top3"/>
    </flow>
    <flow id="f154" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="bottom4E0 E0E1 E1E2 E2E3 E3E4 E4D4 D4C4 C4B4 B4A4 A4left4"/>
    </flow>
    <flow id="f155" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="top4E4 E4E3 E3E2 E2E1 E1E0 E0D0 D0C0 C0B0 B0A0 A0left0"/>
    </flow>
    <flow id="f156" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="left2A2 A2B2 B2C2 C2D2 D2E2 E2E1 E1E0 E0bottom4"/>
    </flow>
    <flow id="f157" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="left1A1 A1B1 B1B2 B2B3 B3B4 B4top1"/>
    </flow>
    <flow id="f158" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="left1A1 A1B1 B1C1 C1D1 D1E1 E1E2 E2E3 E3E4 E4top4"/>
    </flow>
    <flow id="f159" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="top1B4 B4B3 B3C3 C3D3 D3E3 E3right3"/>
    </flow>
    <flow id="f16" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="right4E4 E4D4 D4C4 C4B4 B4A4 A4A3 A3A2 A2A1 A1A0 A0bottom0"/>
    </flow>
    <flow id="f160" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="right2E2 E2E1 E1E0 E0D0 D0C0 C0B0 B0A0 A0left0"/>
    </flow>
    <flow id="f161" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="bottom2C0 C0C1 C1D1 D1E1 E1E2 E2E3 E3E4 E4top4"/>
    </flow>
    <flow id="f162" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="bottom3D0 D0D1 D1D2 D2C2 C2B2 B2A2 A2left2"/>
    </flow>
    <flow id="f163" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="right1E1 E1D1 D1C1 C1C2 C2C3 C3C4 C4top2"/>
    </flow>
    <flow id="f164" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="bottom4E0 E0D0 D0C0 C0B0 B0B1 B1B2 B2B3 B3B4 B4top1"/>
    </flow>
    <flow id="f165" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="top4E4 E4E3 E3E2 E2E1 E1right1"/>
    </flow>
    <flow id="f166" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="top0A4 A4B4 B4B3 B3B2 B2B1 B1B0 B0bottom1"/>
    </flow>
    <flow id="f167" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="top1B4 B4B3 B3B2 B2C2 C2D2 D2E2 E2right2"/>
    </flow>
    <flow id="f168" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="bottom4E0 E0E1 E1E2 E2E3 E3E4 E4top4"/>
    </flow>
    <flow id="f169" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="top1B4 B4B3 B3B2 B2B1 B1B0 B0A0 A0left0"/>
    </flow>
    <flow id="f17" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="top1B4 B4C4 C4C3 C3C2 C2C1 C1C0 C0bottom2"/>
    </flow>
    <flow id="f170" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="bottom2C0 C0B0 B0A0 A0left0"/>
    </flow>
    <flow id="f171" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="right3E3 E3E2 E2D2 D2C2 C2B2 B2A2 A2left2"/>
    </flow>
    <flow id="f172" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="right1E1 E1D1 D1C1 C1C2 C2B2 B2A2 A2left2"/>
    </flow>
    <flow id="f173" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="left2A2 A2B2 B2C2 C2D2 D2E2 E2E3 E3E4 E4top4"/>
    </flow>
    <flow id="f174" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="right1E1 E1D1 D1C1 C1C2 C2C3 C3C4 C4top2"/>
    </flow>
    <flow id="f175" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="bottom4E0 E0D0 D0C0 C0B0 B0A0 A0A1 A1A2 A2A3 A3A4 A4top0"/>
    </flow>
    <flow id="f176" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="right4E4 E4D4 D4C4 C4B4 B4A4 A4top0"/>
    </flow>
    <flow id="f177" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="bottom2C0 C0B0 B0B1 B1B2 B2B3 B3B4 B4top1"/>
    </flow>
    <flow id="f178" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="left4A4 A4A3 A3A2 A2A1 A1left1"/>
    </flow>
    <flow id="f179" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="bottom4E0 E0E1 E1E2 E2E3 E3E4 E4right4"/>
    </flow>
    <flow id="f18" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="top3D4 D4D3 D3D2 D2C2 C2C1 C1C0 C0bottom2"/>
    </flow>
    <flow id="f180" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="top0A4 A4B4 B4C4 C4D4 D4top3"/>
    </flow>
    <flow id="f181" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="bottom3D0 D0C0 C0C1 C1C2 C2C3 C3C4 C4top2"/>
    </flow>
    <flow id="f182" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="bottom1B0 B0B1 B1C1 C1D1 D1D2 D2D3 D3D4 D4top3"/>
    </flow>
    <flow id="f183" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="right0E0 E0D0 D0C0 C0C1 C1B1 B1A1 A1left1"/>
    </flow>
    <flow id="f184" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="right0E0 E0E1 E1E2 E2E3 E3D3 D3C3 C3B3 B3A3 A3left3"/>
    </flow>
    <flow id="f185" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="top1B4 B4B3 B3B2 B2B1 B1B0 B0A0 A0left0"/>
    </flow>
    <flow id="f186" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="top3D4 D4C4 C4B4 B4A4 A4left4"/>
    </flow>
    <flow id="f187" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="left1A1 A1A2 A2B2 B2C2 C2D2 D2E2 E2right2"/>
    </flow>
    <flow id="f188" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="top2C4 C4D4 D4D3 D3D2 D2D1 D1D0 D0bottom3"/>
    </flow>
    <flow id="f189" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="left0A0 A0B0 B0B1 B1B2 B2B3 B3B4 B4top1"/>
    </flow>
    <flow id="f19" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="top0A4 A4B4 B4C4 C4C3 C3C2 C2C1 C1C0 C0bottom2"/>
    </flow>
    <flow id="f190" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="right3E3 E3D3 D3C3 C3B3 B3A3 A3A4 A4top0"/>
    </flow>
    <flow id="f191" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="top1B4 B4C4 C4C3 C3C2 C2C1 C1C0 C0bottom2"/>
    </flow>
    <flow id="f192" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="bottom4E0 E0D0 D0C0 C0C1 C1C2 C2C3 C3C4 C4top2"/>
    </flow>
    <flow id="f193" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="top2C4 C4C3 C3C2 C2B2 B2B1 B1B0 B0bottom1"/>
    </flow>
    <flow id="f194" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="left1A1 A1B1 B1C1 C1C2 C2C3 C3C4 C4top2"/>
    </flow>
    <flow id="f195" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="top4E4 E4E3 E3E2 E2E1 E1right1"/>
    </flow>
    <flow id="f196" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="right4E4 E4E3 E3D3 D3C3 C3B3 B3A3 A3left3"/>
    </flow>
    <flow id="f197" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="right2E2 E2E1 E1E0 E0bottom4"/>
    </flow>
    <flow id="f198" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="left0A0 A0B0 B0C0 C0C1 C1C2 C2C3 C3C4 C4top2"/>
    </flow>
    <flow id="f199" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="bottom3D0 D0D1 D1D2 D2D3 D3D4 D4E4 E4right4"/>
    </flow>
    <flow id="f2" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="left0A0 A0B0 B0C0 C0D0 D0D1 D1D2 D2D3 D3D4 D4top3"/>
    </flow>
    <flow id="f20" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="right2E2 E2D2 D2C2 C2C1 C1C0 C0bottom2"/>
    </flow>
    <flow id="f21" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="bottom4E0 E0D0 D0C0 C0B0 B0B1 B1B2 B2B3 B3B4 B4top1"/>
    </flow>
    <flow id="f22" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="left2A2 A2B2 B2C2 C2C3 C3C4 C4top2"/>
    </flow>
    <flow id="f23" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="right3E3 E3D3 D3C3 C3B3 B3B4 B4top1"/>
    </flow>
    <flow id="f24" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="left1A1 A1B1 B1C1 C1C2 C2C3 C3C4 C4top2"/>
    </flow>
    <flow id="f25" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="top4E4 E4E3 E3E2 E2E1 E1right1"/>
    </flow>
    <flow id="f26" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="bottom4E0 E0E1 E1D1 D1C1 C1B1 B1A1 A1left1"/>
    </flow>
    <flow id="f27" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="bottom0A0 A0B0 B0C0 C0D0 D0D1 D1D2 D2D3 D3D4 D4top3"/>
    </flow>
    <flow id="f28" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="top3D4 D4D3 D3D2 D2D1 D1C1 C1B1 B1A1 A1left1"/>
    </flow>
    <flow id="f29" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="top0A4 A4A3 A3A2 A2left2"/>
    </flow>
    <flow id="f3" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="bottom0A0 A0A1 A1A2 A2A3 A3A4 A4top0"/>
    </flow>
    <flow id="f30" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="right2E2 E2D2 D2D3 D3D4 D4C4 C4B4 B4A4 A4left4"/>
    </flow>
    <flow id="f31" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="bottom3D0 D0C0 C0B0 B0A0 A0bottom0"/>
    </flow>
    <flow id="f32" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="right0E0 E0E1 E1E2 E2E3 E3E4 E4right4"/>
    </flow>
    <flow id="f33" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="bottom2C0 C0C1 C1B1 B1A1 A1left1"/>
    </flow>
    <flow id="f34" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="left2A2 A2A1 A1A0 A0bottom0"/>
    </flow>
    <flow id="f35" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="left4A4 A4B4 B4C4 C4D4 D4D3 D3D2 D2D1 D1D0 D0E0 E0right0"/>
    </flow>
    <flow id="f36" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="left4A4 A4A3 A3A2 A2A1 A1A0 A0bottom0"/>
    </flow>
    <flow id="f37" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="bottom0A0 A0A1 A1A2 A2left2"/>
    </flow>
    <flow id="f38" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="right0E0 E0D0 D0C0 C0C1 C1B1 B1A1 A1left1"/>
    </flow>
    <flow id="f39" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="bottom4E0 E0D0 D0C0 C0B0 B0B1 B1B2 B2B3 B3B4 B4top1"/>
    </flow>
    <flow id="f4" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="right4E4 E4D4 D4C4 C4B4 B4A4 A4top0"/>
    </flow>
    <flow id="f40" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="bottom2C0 C0C1 C1B1 B1A1 A1left1"/>
    </flow>
    <flow id="f41" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="left3A3 A3B3 B3C3 C3C2 C2D2 D2E2 E2right2"/>
    </flow>
    <flow id="f42" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="bottom4E0 E0E1 E1E2 E2E3 E3right3"/>
    </flow>
    <flow id="f43" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="bottom4E0 E0E1 E1E2 E2D2 D2C2 C2B2 B2A2 A2left2"/>
    </flow>
    <flow id="f44" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="top2C4 C4C3 C3B3 B3A3 A3left3"/>
    </flow>
    <flow id="f45" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="left3A3 A3A2 A2A1 A1A0 A0bottom0"/>
    </flow>
    <flow id="f46" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="left1A1 A1A2 A2A3 A3A4 A4left4"/>
    </flow>
    <flow id="f47" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="bottom2C0 C0B0 B0A0 A0left0"/>
    </flow>
    <flow id="f48" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="top4E4 E4D4 D4C4 C4B4 B4A4 A4top0"/>
    </flow>
    <flow id="f49" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="left4A4 A4B4 B4C4 C4top2"/>
    </flow>
    <flow id="f5" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="top0A4 A4B4 B4C4 C4D4 D4E4 E4top4"/>
    </flow>
    <flow id="f50" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="left4A4 A4B4 B4C4 C4D4 D4D3 D3D2 D2D1 D1D0 D0bottom3"/>
    </flow>
    <flow id="f51" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="right0E0 E0D0 D0C0 C0bottom2"/>
    </flow>
    <flow id="f52" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="bottom1B0 B0B1 B1C1 C1D1 D1D2 D2D3 D3D4 D4top3"/>
    </flow>
    <flow id="f53" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="right3E3 E3E2 E2E1 E1E0 E0right0"/>
    </flow>
    <flow id="f54" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="left1A1 A1B1 B1C1 C1C0 C0bottom2"/>
    </flow>
    <flow id="f55" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="top1B4 B4B3 B3B2 B2B1 B1B0 B0C0 C0D0 D0E0 E0right0"/>
    </flow>
    <flow id="f56" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="bottom1B0 B0A0 A0A1 A1A2 A2A3 A3A4 A4top0"/>
    </flow>
    <flow id="f57" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="left3A3 A3B3 B3B2 B2B1 B1B0 B0bottom1"/>
    </flow>
    <flow id="f58" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="bottom4E0 E0D0 D0C0 C0B0 B0bottom1"/>
    </flow>
    <flow id="f59" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="right2E2 E2E1 E1E0 E0D0 D0C0 C0B0 B0A0 A0left0"/>
    </flow>
    <flow id="f6" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="left0A0 A0A1 A1A2 A2A3 A3B3 B3C3 C3D3 D3E3 E3right3"/>
    </flow>
    <flow id="f60" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="top3D4 D4C4 C4B4 B4A4 A4A3 A3A2 A2A1 A1A0 A0bottom0"/>
    </flow>
    <flow id="f61" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="right2E2 E2E1 E1D1 D1C1 C1B1 B1A1 A1left1"/>
    </flow>
    <flow id="f62" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="top4E4 E4E3 E3E2 E2E1 E1E0 E0bottom4"/>
    </flow>
    <flow id="f63" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="bottom4E0 E0D0 D0C0 C0C1 C1C2 C2C3 C3C4 C4top2"/>
    </flow>
    <flow id="f64" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="top1B4 B4B3 B3C3 C3D3 D3E3 E3right3"/>
    </flow>
    <flow id="f65" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="right0E0 E0D0 D0D1 D1D2 D2D3 D3D4 D4top3"/>
    </flow>
    <flow id="f66" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="left1A1 A1B1 B1C1 C1C0 C0D0 D0E0 E0right0"/>
    </flow>
    <flow id="f67" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="top3D4 D4D3 D3D2 D2D1 D1D0 D0E0 E0right0"/>
    </flow>
    <flow id="f68" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="top4E4 E4E3 E3E2 E2right2"/>
    </flow>
    <flow id="f69" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="top4E4 E4E3 E3E2 E2D2 D2C2 C2B2 B2A2 A2left2"/>
    </flow>
    <flow id="f7" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="top1B4 B4C4 C4D4 D4E4 E4E3 E3E2 E2E1 E1E0 E0bottom4"/>
    </flow>
    <flow id="f70" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="bottom3D0 D0D1 D1D2 D2D3 D3D4 D4top3"/>
    </flow>
    <flow id="f71" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="top0A4 A4A3 A3A2 A2A1 A1left1"/>
    </flow>
    <flow id="f72" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="top3D4 D4D3 D3C3 C3B3 B3A3 A3left3"/>
    </flow>
    <flow id="f73" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="bottom4E0 E0D0 D0C0 C0B0 B0B1 B1B2 B2B3 B3B4 B4top1"/>
    </flow>
    <flow id="f74" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="bottom3D0 D0C0 C0B0 B0A0 A0left0"/>
    </flow>
    <flow id="f75" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="top0A4 A4A3 A3A2 A2A1 A1B1 B1C1 C1D1 D1E1 E1right1"/>
    </flow>
    <flow id="f76" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="left3A3 A3B3 B3B2 B2B1 B1C1 C1D1 D1E1 E1right1"/>
    </flow>
    <flow id="f77" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="bottom2C0 C0C1 C1C2 C2C3 C3D3 D3E3 E3right3"/>
    </flow>
    <flow id="f78" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="right4E4 E4D4 D4C4 C4B4 B4B3 B3B2 B2B1 B1B0 B0bottom1"/>
    </flow>
    <flow id="f79" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="bottom0A0 A0A1 A1A2 A2left2"/>
    </flow>
    <flow id="f8" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="right2E2 E2D2 D2D3 D3D4 D4C4 C4B4 B4A4 A4left4"/>
    </flow>
    <flow id="f80" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="bottom1B0 B0C0 C0D0 D0E0 E0E1 E1E2 E2E3 E3E4 E4top4"/>
    </flow>
    <flow id="f81" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="left3A3 A3B3 B3B2 B2B1 B1C1 C1D1 D1E1 E1right1"/>
    </flow>
    <flow id="f82" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="right1E1 E1D1 D1C1 C1B1 B1B2 B2B3 B3B4 B4top1"/>
    </flow>
    <flow id="f83" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="right4E4 E4D4 D4D3 D3D2 D2D1 D1D0 D0bottom3"/>
    </flow>
    <flow id="f84" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="bottom0A0 A0A1 A1A2 A2A3 A3B3 B3C3 C3D3 D3E3 E3E4 E4top4"/>
    </flow>
    <flow id="f85" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="left1A1 A1B1 B1C1 C1D1 D1E1 E1E0 E0bottom4"/>
    </flow>
    <flow id="f86" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="left3A3 A3B3 B3C3 C3D3 D3E3 E3E4 E4top4"/>
    </flow>
    <flow id="f87" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="bottom3D0 D0C0 C0B0 B0A0 A0left0"/>
    </flow>
    <flow id="f88" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="bottom0A0 A0A1 A1A2 A2B2 B2B3 B3B4 B4top1"/>
    </flow>
    <flow id="f89" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="top3D4 D4D3 D3D2 D2D1 D1C1 C1B1 B1A1 A1left1"/>
    </flow>
    <flow id="f9" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="bottom4E0 E0D0 D0C0 C0B0 B0A0 A0A1 A1A2 A2A3 A3A4 A4top0"/>
    </flow>
    <flow id="f90" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="top4E4 E4E3 E3E2 E2D2 D2C2 C2B2 B2A2 A2left2"/>
    </flow>
    <flow id="f91" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="top2C4 C4C3 C3C2 C2B2 B2A2 A2left2"/>
    </flow>
    <flow id="f92" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="right1E1 E1D1 D1D2 D2D3 D3D4 D4top3"/>
    </flow>
    <flow id="f93" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="top4E4 E4D4 D4C4 C4B4 B4top1"/>
    </flow>
    <flow id="f94" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="top1B4 B4B3 B3B2 B2B1 B1B0 B0A0 A0left0"/>
    </flow>
    <flow id="f95" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="right0E0 E0E1 E1E2 E2E3 E3E4 E4top4"/>
    </flow>
    <flow id="f96" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="left1A1 A1B1 B1C1 C1D1 D1D2 D2D3 D3D4 D4top3"/>
    </flow>
    <flow id="f97" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="right1E1 E1D1 D1C1 C1B1 B1A1 A1A2 A2A3 A3A4 A4top0"/>
    </flow>
    <flow id="f98" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="bottom2C0 C0B0 B0B1 B1B2 B2B3 B3B4 B4top1"/>
    </flow>
    <flow id="f99" begin="0.00" end="900.00" period="exp(0.01428571428571428527)">
        <route edges="left0A0 A0B0 B0C0 C0D0 D0D1 D1D2 D2D3 D3D4 D4top3"/>
    </flow>
</routes>
